"""``spindle-sim analyze --envelope`` and ``--runup``: what a monitoring engineer runs on a
recording (ours, or measured data in the formats :mod:`.measured` loads).

The numbers come from :mod:`.core.envelope`, :mod:`.core.order_tracking` and
:mod:`.core.bearing_faults`; this module finds what a recording says about itself (the
operating point in ``/diagnostics``, the speed profile and defects in ``scenario/events``), asks
the model for its bearings' defect frequencies and its structural resonances, and draws.
"""

from __future__ import annotations

import math

import numpy as np

from ...core import bearing_faults as bf
from ...core import envelope as env
from ...core import order_tracking as ot
from ...core.params import RPM, UM, OperatingPoint, with_inputs

EVENTS_TOPIC = '/scenario/events'


def recording_info(path: str) -> dict:
    """{'diagnostics': first /diagnostics values (text), 'events': [(t s, values)]} of an MCAP
    (empty for other files and for recordings without them)."""
    out = {'diagnostics': {}, 'events': []}
    if not str(path).endswith('.mcap'):
        return out
    from ...io.mcap_reader import iter_messages
    try:
        for topic, _, _, msg in iter_messages(path, topics=['/diagnostics', EVENTS_TOPIC]):
            for st in msg.status:
                vals = {kv.key: kv.value for kv in st.values}
                if topic == EVENTS_TOPIC:
                    t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
                    out['events'].append((t, vals))
                elif not out['diagnostics'] and 'speed_rpm' in vals:
                    out['diagnostics'] = vals
    except (ValueError, OSError):
        pass
    return out


def _float(d: dict, key: str, default: float) -> float:
    try:
        v = float(d[key])
        return v if math.isfinite(v) else default
    except (KeyError, TypeError, ValueError):
        return default


def operating_point(info: dict, speed_rpm: float) -> dict:
    """clearance_um, interference_um, preload_n, rotor_model of the recording (the node's
    defaults where it does not say)."""
    d = info['diagnostics']
    start = next((v for _, v in info['events'] if v.get('kind') == 'start'), {})
    src = d or start
    return {'speed_rpm': speed_rpm, 'clearance_um': _float(src, 'clearance_um', 4.0),
            'interference_um': _float(src, 'interference_um', 2.0),
            'preload_n': _float(src, 'preload_n', 450.0),
            'rotor_model': src.get('rotor_model', 'flexible')}


# --- envelope -------------------------------------------------------------------------------
def defect_targets(model, speed_rpm: float, interference_um: float) -> tuple:
    """({'BPFO 7009C': Hz, ...} of both bearings, [kinematics])."""
    kins = bf.model_frequencies(model, max(speed_rpm, 1.0) * RPM, interference_um * UM)
    targets = {}
    for k in kins:
        for key in ('BPFO', 'BPFI', 'BSF', 'FTF'):
            targets[f'{key} {k.bearing}'] = k.frequencies[key]
    return targets, kins


def model_resonances(model, op: dict) -> list:
    """The model's natural frequencies (Hz) at the recording's operating point."""
    from ...core.params import validate_inputs
    from ...core.rotor import rotor_model
    rotor = rotor_model(op['rotor_model'] if op['rotor_model'] in ('lumped', 'flexible')
                        else 'flexible', model)
    opp = validate_inputs(max(op['speed_rpm'], 1.0), op['clearance_um'], op['interference_um'])
    system = rotor.build(model, OperatingPoint(opp.speed, opp.clearance, opp.interference))
    return [float(f) for f in rotor.natural_frequencies(system, rotor.equilibrium(system))]


def envelope_analysis(rec, model, band=None, width_hz: float = 4000.0, axis: str = 'y',
                      harmonics: int = 3, tolerance: float = 0.01,
                      threshold_db: float = 15.0) -> dict:
    """The envelope analysis of a loaded :class:`.measured.Record` (module docstring of
    :mod:`.core.envelope`), the defect frequencies of the model's bearings at the record's
    speed and preload marked and matched."""
    s = rec.series
    x = s.y if axis == 'y' and s.y is not None else s.x
    axis = 'y' if x is s.y else 'x'
    fs = s.sample_rate
    info = recording_info(rec.path)
    op = operating_point(info, rec.speed_rpm)
    m = with_inputs(model, preload_n=op['preload_n'])
    targets, _ = defect_targets(m, rec.speed_rpm, op['interference_um'])
    note = None
    if band is None:
        f_min = 3.0 * max(targets.values())
        res = model_resonances(m, op)
        (lo, hi), centre, table, source = env.choose_band(
            x, fs, res, f_min, width_hz,
            _float(info['diagnostics'], 'vibrometer.bandwidth_hz', 0.45 * fs))
        note = (f"band around the model's resonance at {centre:.0f} Hz (of "
                f'{", ".join(f"{c:.0f}" for c, _ in table)} Hz, the one with the most power)'
                if source == 'model' else
                f'no model resonance above {f_min:.0f} Hz: the band of the record with the '
                'most power')
    else:
        lo, hi = band
        centre, table = 0.5 * (lo + hi), []
    f, amp = env.envelope_spectrum(x, fs, (lo, hi))
    matches = env.match_frequencies(f, amp, targets, harmonics, tolerance, threshold_db,
                                    f_max=hi - lo)
    found = [mm for mm in matches if mm['match']]
    return {'file': rec.path, 'axis': axis, 'speed_rpm': rec.speed_rpm,
            'speed_source': rec.speed_source, 'preload_n': op['preload_n'],
            'interference_um': op['interference_um'], 'band_hz': [lo, hi],
            'band_choice': note or 'given', 'resolution_hz': float(f[1] - f[0]),
            'defect_frequencies_hz': targets, 'tolerance_pct': 100 * tolerance,
            'threshold_db': threshold_db, 'matches': found,
            'checked': matches, '_spectrum': (f, amp)}


def envelope_figure(result: dict, fmax: float | None = None, ax=None):
    """The envelope spectrum with the defect frequencies (and harmonics) marked."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    if ax is None:
        fig, ax = plt.subplots(figsize=(10, 4.5), layout='constrained')
    else:
        fig = ax.figure
    f, amp = result['_spectrum']
    fmax = fmax or 3.5 * max(v for k, v in result['defect_frequencies_hz'].items()
                             if k.startswith('BPFI'))
    sel = f <= fmax
    ax.plot(f[sel], amp[sel] * 1e9, 'k-', lw=0.7)
    colours = {'BPFO': 'tab:red', 'BPFI': 'tab:blue', 'BSF': 'tab:green', 'FTF': 'tab:orange'}
    for name, f0 in result['defect_frequencies_hz'].items():
        kind, bearing = name.split()
        ls = '-' if bearing == '7009C' else ':'
        for k in range(1, 4):
            if k * f0 <= fmax:
                ax.axvline(k * f0, color=colours[kind], ls=ls, lw=0.8, alpha=0.6,
                           label=name if k == 1 else None)
    for mm in result['matches'][:5]:
        ax.annotate(f'{mm["name"]} {mm["harmonic"]}x', (mm['found_hz'], mm['amplitude'] * 1e9),
                    fontsize=7, xytext=(3, 3), textcoords='offset points')
    lo, hi = result['band_hz']
    ax.set_title(f'envelope spectrum, {result["axis"]}, band {lo:.0f}-{hi:.0f} Hz, '
                 f'{result["speed_rpm"]:.0f} rpm')
    ax.set_xlabel('frequency (Hz); solid: 7009C (front), dotted: 7008C (rear)')
    ax.set_ylabel('envelope amplitude (nm)')
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=4)
    return fig


# --- run-up ---------------------------------------------------------------------------------
def speed_knots(info: dict, t_end: float):
    """(t, w rad/s) knots of the speed profile the recording's scenario events describe (the
    engine's ramps: from the speed then, at the acceleration then, to the target), or, without
    events, its /diagnostics speeds (None when it has neither)."""
    ev = [(t, v) for t, v in info['events'] if 'speed_rpm' in v or
          'spindle_acceleration_rpm_s' in v]
    if not ev:
        return None
    t, w = 0.0, None
    target = rate = None
    knots = []

    def advance(to):
        nonlocal t, w
        if w != target:
            land = t + abs(target - w) / rate
            if land <= to:
                knots.append((land, target))
                w = target
            else:
                w = w + math.copysign(rate, target - w) * (to - t)
        if knots[-1][0] < to:
            knots.append((to, w))
        t = to
    for te, v in ev:
        if w is None:
            w = target = _float(v, 'speed_rpm', 0.0)
            rate = _float(v, 'spindle_acceleration_rpm_s', 2000.0)
            knots.append((te, w))
            continue
        advance(te)
        target = _float(v, 'speed_rpm', target)
        rate = _float(v, 'spindle_acceleration_rpm_s', rate)
    advance(max(t_end, t))
    kt = np.array([k[0] for k in knots])
    kw = np.array([k[1] for k in knots]) * RPM
    return kt, kw


def runup_analysis(rec, model=None, axis: str = 'x', revolutions: float = 20.0,
                   prominence: float = 1.5) -> dict:
    """Order tracking (1X, 2X) of a run-up / coast-down record, critical speeds as
    ``calibrate --critical-speeds-rpm`` ranges."""
    s = rec.series
    x = s.y if axis == 'y' and s.y is not None else s.x
    axis = 'y' if x is s.y else 'x'
    info = recording_info(rec.path)
    knots = speed_knots(info, float(s.time[-1]))
    if knots is None:
        raise ValueError(f'{rec.path}: --runup needs the speed profile: a recording with '
                         f'{EVENTS_TOPIC} (a scenario, spindle-sim simulate --scenario or the '
                         'node with scenario_file)')
    kt, kw = knots
    theta = ot.shaft_angle(s.time, kt, kw)
    w = ot.speed_profile(s.time, kt, kw)
    tr = ot.order_track(s.time, x, theta, w, (1.0, 2.0), revolutions)
    crit = ot.find_critical_speeds(tr['speed_rpm'], tr['amplitude'][0], tr['phase_deg'][0],
                                   prominence)
    top, bottom = kw.max(), kw.min()
    direction = ('run-up and coast-down' if top > max(kw[0], kw[-1]) else
                 'coast-down and run-up' if bottom < min(kw[0], kw[-1]) else
                 'run-up' if kw[-1] > kw[0] else 'coast-down' if kw[-1] < kw[0]
                 else 'constant speed')
    return {'file': rec.path, 'axis': axis, 'direction': direction,
            'speed_range_rpm': [float(kw.min() / RPM), float(kw.max() / RPM)],
            'revolutions_per_window': revolutions, 'windows': int(tr['t'].size),
            'critical_speeds': crit, 'critical_speeds_rpm': ot.critical_speed_ranges(crit),
            '_track': tr}


def bode_figure(result: dict, ax=None):
    """1X and 2X amplitude and phase against speed (Bode plot); critical speeds shaded."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    if ax is None:
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 6), sharex=True, layout='constrained')
    else:
        fig, a1 = ax.figure, ax
        a2 = a1.twinx()
    tr = result['_track']
    for k, o in enumerate(tr['orders']):
        a1.plot(tr['speed_rpm'], tr['amplitude'][k] * 1e6, lw=1, label=f'{o:g}X')
        a2.plot(tr['speed_rpm'], tr['phase_deg'][k], lw=1, label=f'{o:g}X')
    for c in result['critical_speeds']:
        for a in (a1, a2):
            a.axvspan(c['lo_rpm'], c['hi_rpm'], color='0.85', zorder=0)
    a1.set_ylabel(f'amplitude, {result["axis"]} (um 0-peak)')
    a2.set_ylabel('phase lag (deg)')
    a2.set_xlabel('speed (rpm); shaded: critical speeds (half-power ranges)')
    a1.set_title(f'{result["direction"]}: order tracking, '
                 f'{result["revolutions_per_window"]:g} revolutions per point')
    for a in (a1, a2):
        a.grid(True, alpha=0.3)
        a.legend(fontsize=8)
    return fig


def waterfall_figure(rec, result: dict, fmax_order: float = 5.0, rows: int = 60, ax=None):
    """Spectra of successive stretches of the record against speed (waterfall as a colour map,
    orders as lines)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    s = rec.series
    x = s.y if result['axis'] == 'y' and s.y is not None else s.x
    fs = s.sample_rate
    tr = result['_track']
    n = x.size // rows
    nfft = 1 << int(math.floor(math.log2(max(n, 64))))
    spk, spd = [], []
    for i in range(rows):
        seg = x[i * n:i * n + nfft]
        if seg.size < nfft:
            break
        wdw = np.hanning(nfft)
        spk.append(np.abs(np.fft.rfft((seg - seg.mean()) * wdw)) * 2 / wdw.sum())
        tm = s.time[i * n + nfft // 2]
        spd.append(float(np.interp(tm, tr['t'], tr['speed_rpm'])))
    f = np.fft.rfftfreq(nfft, 1 / fs)
    fmax = fmax_order * max(spd) / 60.0
    sel = f <= fmax
    if ax is None:
        fig, ax = plt.subplots(figsize=(9, 5.5), layout='constrained')
    else:
        fig = ax.figure
    img = np.log10(np.maximum(np.array(spk)[:, sel] * 1e6, 1e-6))
    spd = np.array(spd)
    monotonic = np.all(np.diff(spd) >= 0) or np.all(np.diff(spd) <= 0)
    # a run-up and coast-down in one record: rows against time (the speed is not monotonic)
    rows_y = spd if monotonic else (np.arange(spd.size) * n + nfft // 2) / fs + s.time[0]
    ax.pcolormesh(f[sel], rows_y, img, shading='nearest', cmap='viridis')
    for o in (1, 2, 3):
        ax.plot(o * spd / 60.0, rows_y, 'w--', lw=0.6)
    ax.set_xlabel('frequency (Hz); dashed: 1X, 2X, 3X')
    ax.set_ylabel('speed (rpm)' if monotonic else
                  f'time (s); speed {spd.min():.0f}-{spd.max():.0f} rpm')
    ax.set_title('waterfall: log10 amplitude (um)')
    return fig


def strip(result: dict) -> dict:
    """The result without its arrays (for --json)."""
    return {k: v for k, v in result.items() if not k.startswith('_')}


__all__ = ['recording_info', 'envelope_analysis', 'envelope_figure', 'runup_analysis',
           'bode_figure', 'waterfall_figure', 'speed_knots', 'defect_targets', 'strip']
