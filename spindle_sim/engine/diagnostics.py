"""What ``/diagnostics`` says: level, message and values from an engine snapshot.

One reporter for the node (once a wall-clock second, with the real-time factor and the
recording's state) and the headless recorder (once a simulated second). Levels: WARN near a
critical speed, above the amplitude limit, after a failed retune, or when blocks were published
late (overruns) since the last report; ERROR after a divergence or a recording failure.
Values that do not exist (no 1X at standstill, no real-time factor headless) read ``n/a``.
"""

from __future__ import annotations

import math

import numpy as np

from ..core.params import UM
from .messages import ERROR, OK, WARN

NATURAL_KEYS = 4               # natural_frequency_1_hz ... _4_hz on /diagnostics


class DiagnosticsReporter:
    """Keeps what the previous report saw, so each report speaks of the interval since."""

    def __init__(self):
        self._prev = None               # (wall s, published index, overruns)
        self._divergences = 0

    def report(self, s: dict, v: dict, reference, fs: float, wall: float | None = None,
               problems=(), extra=()):
        """(level, message, [(key, value)]) for snapshot ``s`` and parameter values ``v``."""
        idx = s['published_index']
        rtf = math.nan
        prev = self._prev
        if wall is not None and prev is not None and wall > prev[0]:
            rtf = (idx - prev[1]) / fs / (wall - prev[0])
        overruns_new = s['overruns'] - (prev[2] if prev else 0)
        self._prev = (wall if wall is not None else 0.0, idx, s['overruns'])
        level, found = OK, []

        def warn(text, lv=WARN):
            nonlocal level
            level = max(level, lv)
            found.append(text)

        info = s['info']
        f1x = s['speed_rpm'] / 60.0
        nat = info.get('natural_hz')
        if nat is not None and f1x > 0:
            near = next((fn for fn in nat if abs(f1x - fn) <= v['critical_speed_margin'] * fn),
                        None)
            if near is not None:
                warn(f'near a critical speed: 1X {f1x:.1f} Hz, natural frequency {near:.1f} Hz '
                     f'({near * 60:.0f} rpm)')
        amp0p = 0.5 * float(np.max(s['p2p'])) / UM
        if amp0p > v['amplitude_limit_um']:
            warn(f'amplitude {amp0p:.3g} um above the limit {v["amplitude_limit_um"]:g} um')
        if s['build_error']:
            warn(f'stiffness retune failed: {s["build_error"]}')
        if overruns_new > 0:
            warn(f'{overruns_new} block(s) published late since the last report: the machine '
                 'does not keep up with real_time_factor '
                 f'{v["real_time_factor"]:g}')
        if s['divergences'] > self._divergences:
            warn(f'diverged ({s["divergences"] - self._divergences} time(s)), reset to '
                 f'equilibrium: {s["last_divergence"]}', ERROR)
        self._divergences = s['divergences']
        for lv, text in problems:
            warn(text, lv)
        message = '; '.join(found) if found else 'running'
        sup = info.get('supports') or {}
        values = [
            ('rotor_model', s.get('rotor_model', '')), ('probe_station', s.get('station', '')),
            ('speed_rpm', s['speed_rpm']), ('target_speed_rpm', s['target_rpm']),
            ('clearance_um', v['clearance_um']), ('interference_um', v['interference_um']),
            ('unbalance_gmm', v['unbalance_gmm']), ('preload_n', v['preload_n']),
            ('temperature_scale', v['temperature_scale']),
        ]
        for side, d in sup.items():
            values += [(f'{side}_K_r_n_per_um', d['K_r'] * 1e-6),
                       (f'{side}_K_b_n_per_um', d['K_b'] * 1e-6),
                       (f'{side}_effective_clearance_um', d['clearance'] / UM)]
        h1, h2 = s['h1'], s['h2']
        values += [
            ('stiffness_at_rpm', info.get('system_rpm', math.nan)),
        ]
        # one key per mode (the lowest NATURAL_KEYS), numbers a monitor can plot
        values += [(f'natural_frequency_{i + 1}_hz', float(f)) for i, f in
                   enumerate((nat if nat is not None else [])[:NATURAL_KEYS])]
        values += [
            ('amplitude_1x_x_um', h1[0] / UM), ('amplitude_1x_y_um', h1[1] / UM),
            ('amplitude_2x_x_um', h2[0] / UM), ('amplitude_2x_y_um', h2[1] / UM),
            ('peak_to_peak_x_um', float(s['p2p'][0]) / UM),
            ('peak_to_peak_y_um', float(s['p2p'][1]) / UM),
            ('vibrometer_zero_x_um', reference[0] / UM),
            ('vibrometer_zero_y_um', reference[1] / UM),
            ('true_peak_to_peak_x_um', float(s['true_p2p'][0]) / UM),
            ('true_peak_to_peak_y_um', float(s['true_p2p'][1]) / UM),
            ('window_s', s['window_s']), ('motion', s['motion']),
            ('real_time_factor', rtf), ('real_time_factor_target', v['real_time_factor']),
            ('overruns', s['overruns']), ('overruns_last_interval', overruns_new),
            ('resyncs', s['resyncs']), ('max_lateness_ms', s['max_lateness'] * 1e3),
            ('sim_time_s', idx / fs), ('samples', s['samples']), ('blocks', s['blocks']),
            ('decimated_samples', s['decimated']),
            ('decimated_dropped', s.get('decimated_dropped', 0)), ('spectra', s['spectra']),
            ('vibrometer_clipped_samples', s['clipped']), ('substeps', info.get('substeps')),
            ('divergences', s['divergences']),
        ]
        values += list(extra)
        if s['anchor'] is not None:
            values += [('pacing_anchor_monotonic_s', f'{s["anchor"][0]:.9f}'),
                       ('pacing_anchor_sim_s', f'{s["anchor"][1]:.9f}')]
        return level, message, values


__all__ = ['DiagnosticsReporter']
