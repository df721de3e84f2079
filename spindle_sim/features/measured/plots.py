"""Figures of the ``measured`` feature (matplotlib Agg): the overlay and amplitude against speed
of ``analyze`` / ``compare`` (Figs. 21, 22 analogues), the envelope spectrum, Bode plot and
waterfall of ``analyze --envelope`` / ``--runup``. They draw what :mod:`.compute` and
:mod:`.monitoring` compute.
"""

from __future__ import annotations

from ..plots import finish_axes, plt   # plt with the Agg backend
from .compute import amplitude_vs_speed, overlay_data
from .monitoring import waterfall_data


def overlay_figure(records, labels, title=''):
    """Time series, spectrum and orbit of records on top of each other (Fig. 21 analogue)."""
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2), layout='constrained')
    data = overlay_data(records, labels)
    for d in data:
        axes[0].plot(d['t'], d['x_um'], lw=0.8, label=f'{d["label"]} x')
        axes[1].plot(d['f'], d['amplitude_um'], lw=0.8, label=d['label'])
        if d['orbit_um'] is not None:
            axes[2].plot(*d['orbit_um'], lw=0.5, label=d['label'])
    axes[1].set_xlim(0, 6 * data[0]['rotation_frequency'])
    axes[2].set_aspect('equal', adjustable='datalim')
    for ax, xlabel, ylabel, t in zip(axes, ('time (s)', 'frequency (Hz)', 'x (um)'),
                                     ('x, mean removed (um)', 'amplitude (um)', 'y (um)'),
                                     (title, '', '')):
        finish_axes(ax, xlabel, ylabel, t, fontsize=7)
    return fig


def amplitude_vs_speed_figure(groups):
    """0-peak amplitude about the mean and peak-to-peak against speed for groups of records
    (Fig. 22 analogue; a vibrometer has no absolute zero: both are offset-free).

    ``groups``: {label: [Record, ...]}.
    """
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2), layout='constrained')
    for ax, key, name in zip(axes, ('zero_peak', 'range'),
                             ('0-peak about the mean', 'peak-to-peak')):
        for (label, axis), (speeds, vals) in amplitude_vs_speed(groups, key).items():
            ax.plot(speeds, vals, '--' if axis == 'x' else '-', marker='o', ms=4,
                    label=f'{label} {axis}')
        finish_axes(ax, 'speed (rpm)', f'{name} (um)')
    return fig


def envelope_figure(result: dict, fmax: float | None = None, ax=None):
    """The envelope spectrum with the defect frequencies (and harmonics) marked."""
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



def bode_figure(result: dict, ax=None):
    """1X and 2X amplitude and phase against speed (Bode plot); critical speeds shaded."""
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
    orders as lines; :func:`.monitoring.waterfall_data`)."""
    w = waterfall_data(rec, result, fmax_order, rows)
    if ax is None:
        fig, ax = plt.subplots(figsize=(9, 5.5), layout='constrained')
    else:
        fig = ax.figure
    spd = w['speed_rpm']
    ax.pcolormesh(w['f'], w['rows'], w['log_amplitude'], shading='nearest', cmap='viridis')
    for o in (1, 2, 3):
        ax.plot(o * spd / 60.0, w['rows'], 'w--', lw=0.6)
    ax.set_xlabel('frequency (Hz); dashed: 1X, 2X, 3X')
    ax.set_ylabel('speed (rpm)' if w['monotonic'] else
                  f'time (s); speed {spd.min():.0f}-{spd.max():.0f} rpm')
    ax.set_title('waterfall: log10 amplitude (um)')
    return fig


__all__ = ['overlay_figure', 'amplitude_vs_speed_figure', 'envelope_figure', 'bode_figure',
           'waterfall_figure']
