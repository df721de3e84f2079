"""``spindle-sim analyze`` and ``spindle-sim compare``: recorded or measured vibrometer data
(MCAP or CSV) against each other and against the model (paper Sec. 4, Figs. 21 and 22).

Loading goes through :mod:`spindle_sim.io`, the numbers through :mod:`spindle_sim.core.signals`;
:mod:`.plots` draws the pictures from what :func:`overlay_data` and :func:`amplitude_vs_speed`
give.
"""

from __future__ import annotations

import errno
import math
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...core.analysis import amplitude_spectrum
from ...core.signals import compare_summaries, signal_summary


OUR_TOPIC = '/vibrometer/displacement'


@dataclass(frozen=True)
class Record:
    """One loaded record: the series, its speed (and where it came from) and its summary."""

    path: str
    series: object                # io.csv_import.MeasuredSeries
    speed_rpm: float | None
    speed_source: str             # 'given', 'recording', 'estimated from the spectrum'
    summary: dict
    notes: tuple


def _speed_from_mcap(path: str) -> float | None:
    """The speed the simulator wrote into /diagnostics, if the file is one of ours."""
    from ...io.mcap_reader import iter_messages
    try:
        for topic, _, _, msg in iter_messages(path, topics=['/diagnostics']):
            for status in msg.status:
                for kv in status.values:
                    key = kv.key.lower()
                    if 'speed' in key and 'rpm' in key and 'target' not in key:
                        return float(kv.value)
    except (ValueError, OSError):
        return None
    return None


def load(path, speed_rpm=None, filter_window=5, t_start=None, duration=None,
         csv_options=None) -> Record:
    """Load an MCAP (our recordings or a measured float-array / stamped-vector topic) or a CSV
    export, cut it to [t_start, t_start + duration] and summarise it."""
    from ...io.csv_import import import_csv, import_mcap
    p = str(path)
    if not Path(p).is_file():
        raise FileNotFoundError(errno.ENOENT, 'no such file', p)
    notes = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        if p.endswith('.mcap'):
            opts = {k: v for k, v in (csv_options or {}).items()
                    if k in ('topic', 'unit', 'scale_um_per_v')}
            s = import_mcap(p, **opts)
        else:
            s = import_csv(p, **(csv_options or {}))
    notes += [str(w.message) for w in caught] + list(s.notes)
    t, x, y = s.time, s.x, s.y
    t0 = t[0] + (t_start or 0.0)
    t1 = t0 + duration if duration else t[-1]
    keep = (t >= t0) & (t <= t1)
    if keep.sum() < 16:
        raise ValueError(f'{p}: only {int(keep.sum())} samples between {t0:g} and {t1:g} s')
    x = x[keep]
    y = None if y is None else y[keep]
    if not keep.all():                          # the record is what was analysed
        from dataclasses import replace
        s = replace(s, time=t[keep], x=x, y=y)
    source = 'given'
    if speed_rpm is None and p.endswith('.mcap'):
        speed_rpm = _speed_from_mcap(p)
        source = 'recording'
    f_rot = speed_rpm / 60.0 if speed_rpm else None
    summary = signal_summary(x, y, s.sample_rate, f_rot, filter_window)
    if f_rot is None:
        speed_rpm = summary['rotation_frequency'] * 60.0
        source = 'estimated from the spectrum'
    return Record(p, s, float(speed_rpm), source, summary, tuple(notes))


KEYS = ('FTF', 'BPFO', 'BPFI', 'BSF')        # bearing-frequencies, in this order


def frequencies_json(model, bearing: str, speed_rpm: float, interference_um: float) -> dict:
    """``bearing-frequencies``: the defect frequencies of one of the model's bearings with the
    contact angles Jones' model computes, and the textbook values at the nominal angle."""
    from ...core import bearing_faults as bf
    from ...core.params import RPM, UM, check_range
    check_range('speed_rpm', speed_rpm)
    check_range('interference_um', interference_um)
    side = bf.side_of_bearing(model, bearing)
    k = bf.bearing_kinematics(model, side, speed_rpm * RPM, interference_um * UM)
    b = model.bearing(side)
    nominal = bf.textbook_frequencies(b.pitch_d, b.ball_d, b.n_balls, b.contact_angle,
                                      speed_rpm / 60.0)
    return {'bearing': k.bearing, 'position': 'front' if side == 'left' else 'rear',
            'speed_rpm': speed_rpm, 'shaft_hz': speed_rpm / 60.0,
            'preload_n': model.preload, 'interference_um': interference_um,
            'n_balls': b.n_balls, 'ball_d_mm': b.ball_d * 1e3, 'pitch_d_mm': b.pitch_d * 1e3,
            'contact_angle_inner_deg': math.degrees(k.contact_angle_inner),
            'contact_angle_outer_deg': math.degrees(k.contact_angle_outer),
            'nominal_contact_angle_deg': math.degrees(b.contact_angle),
            'frequencies_hz': {key: k.frequencies[key] for key in KEYS},
            'orders': {key: k.orders[key] for key in KEYS},
            'textbook_nominal_hz': {key: nominal[key] for key in KEYS}}


def _um(v):
    return None if v is None else round(float(v) * 1e6, 6)


def record_json(r: Record) -> dict:
    s = r.summary
    out = {'file': r.path, 'speed_rpm': round(r.speed_rpm, 3), 'speed_source': r.speed_source,
           'rotation_frequency_hz': s['rotation_frequency'], 'sample_rate_hz': s['sample_rate'],
           'samples': s['samples'], 'filter_window': s['filter_window'], 'notes': list(r.notes)}
    for axis in ('x', 'y'):          # as a vibrometer sees them, each under its own name
        a = s[axis]
        out[f'zero_peak_{axis}_um'] = None if a is None else _um(a['zero_peak'])
        out[f'p2p_{axis}_um'] = None if a is None else _um(a['range'])
    for axis in ('x', 'y'):
        a = s[axis]
        if a is None:
            out[axis] = None
            continue
        out[axis] = {'range_um': _um(a['range']), 'amplitude_um': _um(a['amplitude']),
                     'zero_peak_um': _um(a['zero_peak']),
                     'rms_um': _um(a['rms']),
                     'harmonics_um': {f'{o:g}X': _um(v) for o, v in a['harmonics'].items()}}
    return out


def errors_json(err: dict) -> dict:
    out = {}
    for k, v in err.items():
        if isinstance(v, dict):
            scale = 1.0 if k == 'rotation_frequency' else 1e6
            unit = 'hz' if k == 'rotation_frequency' else 'um'
            out[k] = {f'sim_{unit}': v['sim'] * scale, f'measured_{unit}': v['measured'] * scale,
                      f'abs_error_{unit}': v['abs_error'] * scale,
                      'pct_error': v['pct_error'] if math.isfinite(v['pct_error']) else None}
        else:
            out[k] = v
    return out


def compare(sim: Record, meas: Record) -> dict:
    return compare_summaries(sim.summary, meas.summary)


# --- the figures' data (drawn by .plots) ------------------------------------------------------
def _filtered(r: Record, axis: str):
    from ...core.signals import median_average_filter
    v = getattr(r.series, axis)
    return None if v is None else median_average_filter(v, r.summary['filter_window'])


def overlay_data(records, labels) -> list:
    """Per record, what the overlay draws: the filtered x (mean removed, um) over its first 8
    revolutions, its amplitude spectrum (um), the orbit (um, mean removed; None without y)."""
    out = []
    for r, label in zip(records, labels):
        x = _filtered(r, 'x')
        fs = r.summary['sample_rate']
        n = min(len(x), int(fs * 8 / r.summary['rotation_frequency']))    # 8 revolutions
        f, a = amplitude_spectrum(x, fs)
        y = _filtered(r, 'y')
        out.append({'label': label, 't': np.arange(n) / fs, 'x_um': (x[:n] - x.mean()) * 1e6,
                    'f': f, 'amplitude_um': a * 1e6,
                    'orbit_um': None if y is None else ((x - x.mean()) * 1e6,
                                                        (y - y.mean()) * 1e6),
                    'rotation_frequency': r.summary['rotation_frequency']})
    return out


def amplitude_vs_speed(groups, key: str) -> dict:
    """{(label, axis): (speeds rpm, values um)} of the summary's ``key`` ('zero_peak', 'range')
    for groups of records ``{label: [Record, ...]}``, sorted by speed (NaN for a missing axis)."""
    out = {}
    for label, recs in groups.items():
        recs = sorted(recs, key=lambda r: r.speed_rpm)
        for axis in ('x', 'y'):
            out[(label, axis)] = ([r.speed_rpm for r in recs],
                                  [r.summary[axis][key] * 1e6 if r.summary[axis] else np.nan
                                   for r in recs])
    return out
