"""``spindle-sim analyze`` and ``spindle-sim compare``: recorded or measured vibrometer data
(MCAP or CSV) against each other and against the model (paper Sec. 4, Figs. 21 and 22).

Loading goes through :mod:`spindle_sim.io`, the numbers through :mod:`spindle_sim.core.signals`,
the pictures through :mod:`spindle_sim.features.plots`.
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


# --- figures -----------------------------------------------------------------------------------
def _filtered(r: Record, axis: str):
    from ...core.signals import median_average_filter
    v = getattr(r.series, axis)
    return None if v is None else median_average_filter(v, r.summary['filter_window'])


def overlay_figure(records, labels, title=''):
    """Time series, spectrum and orbit of records on top of each other (Fig. 21 analogue)."""
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2), layout='constrained')
    for r, label in zip(records, labels):
        x = _filtered(r, 'x')
        fs = r.summary['sample_rate']
        n = min(len(x), int(fs * 8 / r.summary['rotation_frequency']))    # 8 revolutions
        t = np.arange(n) / fs
        axes[0].plot(t, (x[:n] - x.mean()) * 1e6, lw=0.8, label=f'{label} x')
        f, a = amplitude_spectrum(x, fs)
        axes[1].plot(f, a * 1e6, lw=0.8, label=label)
        y = _filtered(r, 'y')
        if y is not None:
            axes[2].plot((x - x.mean()) * 1e6, (y - y.mean()) * 1e6, lw=0.5, label=label)
    axes[0].set_xlabel('time (s)')
    axes[0].set_ylabel('x, mean removed (um)')
    axes[1].set_xlim(0, 6 * records[0].summary['rotation_frequency'])
    axes[1].set_xlabel('frequency (Hz)')
    axes[1].set_ylabel('amplitude (um)')
    axes[2].set_xlabel('x (um)')
    axes[2].set_ylabel('y (um)')
    axes[2].set_aspect('equal', adjustable='datalim')
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    axes[0].set_title(title)
    return fig


def amplitude_vs_speed_figure(groups):
    """0-peak amplitude about the mean and peak-to-peak against speed for groups of records
    (Fig. 22 analogue; a vibrometer has no absolute zero: both are offset-free).

    ``groups``: {label: [Record, ...]}.
    """
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2), layout='constrained')
    for ax, key, name in zip(axes, ('zero_peak', 'range'),
                             ('0-peak about the mean', 'peak-to-peak')):
        for label, recs in groups.items():
            recs = sorted(recs, key=lambda r: r.speed_rpm)
            for axis, style in (('x', '--'), ('y', '-')):
                vals = [r.summary[axis][key] * 1e6 if r.summary[axis] else np.nan
                        for r in recs]
                ax.plot([r.speed_rpm for r in recs], vals, style, marker='o', ms=4,
                        label=f'{label} {axis}')
        ax.set_xlabel('speed (rpm)')
        ax.set_ylabel(f'{name} (um)')
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    return fig
