"""Figures of the ``figures`` feature (matplotlib Agg): the paper-figure analogues drawn from the
data :class:`~spindle_sim.features.figures.compute.FigureSet` computes, and the Campbell
diagram of :func:`spindle_sim.core.flexible.campbell.campbell` (``campbell``, ``calibrate``).
Nothing here computes physics.
"""

from __future__ import annotations

from .. import plots
from ..plots import FIG3_MARKS, FIG6_MARKS, finish_axes, plt   # plt with the Agg backend


def plot_campbell(result: dict, ax=None, title: str = ''):
    """The Campbell diagram on ``ax`` (a new figure if None); returns the figure."""
    if ax is None:
        fig, ax = plt.subplots(figsize=(8, 5.5))
    else:
        fig = ax.figure
    s = result['speed_rpm']
    for j in range(result['forward_hz'].shape[1]):
        ax.plot(s, result['forward_hz'][:, j], 'b-', lw=1.2, label='forward' if j == 0 else None)
        ax.plot(s, result['backward_hz'][:, j], 'r--', lw=1.2,
                label='backward' if j == 0 else None)
    for order, style in ((1.0, 'k-'), (2.0, 'k:')):
        ax.plot(s, order * s / 60.0, style, lw=0.8, label=f'{order:g}X')
    for c in result['critical']:
        ax.plot(c['speed_rpm'], c['frequency_hz'], 'ko', ms=4)
    for lo, hi in ((6000, 8000), (12000, 14000)):
        ax.axvspan(lo, hi, color='0.9', zorder=0)
    top = max(2.2 * s.max() / 60.0, 1.0)
    ax.set_ylim(0, top)
    ax.set_xlabel('speed (rpm); shaded: the rig critical ranges (paper Fig. 22)')
    ax.set_ylabel('whirl frequency (Hz)')
    ax.set_title(title or 'Campbell diagram')
    ax.legend(loc='upper left', fontsize=8)
    return fig


def fig03_06(d: dict) -> list:
    return [('fig03_outer_ring_stiffness.png', plots.plot_stiffness_curves(
                d['clearance_um'], d['outer'], xlabel='clearance fit C0 (um)',
                title='7009C outer ring (Fig. 3)', marks=FIG3_MARKS)),
            ('fig06_inner_ring_stiffness.png', plots.plot_stiffness_curves(
                d['interference_um'], d['inner'], xlabel='interference fit (um)',
                title='7009C inner ring (Fig. 6)', marks=FIG6_MARKS))]


def fig09_11(d: dict) -> list:
    speeds = d['speeds']
    fig, axes = plt.subplots(2, 1, figsize=(9, 7), layout='constrained', sharex=True)
    plots.plot_bifurcation(speeds, d['sections'], ax=axes[0],
                           title='Fig. 9 analogue: C0 4 um, dI 10 um, each speed from '
                                 'its static equilibrium')
    plots.plot_curves(speeds, d['max_um'], marker=None, xlabel='speed (rpm)',
                      ylabel='max |displacement| (um)', ax=axes[1])
    fig11, ax = plt.subplots(figsize=(9, 4.2), layout='constrained')
    for label, y_um in d['fits_max_y_um'].items():
        ax.plot(speeds, y_um, lw=0.9, label=label)
    finish_axes(ax, 'speed (rpm)', f'max |{d["yl"]}| (um)', 'Fig. 11 analogue: three fits')
    return [('fig09_bifurcation.png', fig), ('fig11_bifurcation_fits.png', fig11)]


def fig10(d: dict) -> list:
    fig, axes = plt.subplots(2, 2, figsize=(10, 8), layout='constrained')
    for ax, p in zip(axes.ravel(), d['panels']):
        plots.plot_phase_poincare(p['x'], p['v'], p['px'], p['pv'], ax=ax, title=p['title'])
    return [('fig10_phase_poincare.png', fig)]


def fig12_14(d: dict) -> list:
    fig12, axes = plt.subplots(2, 1, figsize=(9, 7), layout='constrained')
    plots.plot_time_series(d['t'], d['series'],
                           title='Fig. 12 analogue: 10000 rpm, C0 4 um, dI 10 um', ax=axes[0])
    plots.plot_spectrum(d['f'], d['spectra'], f_rot=d['f_rot'], fmax=1000, ax=axes[1])
    fig13, ax = plt.subplots(figsize=(9, 4.2), layout='constrained')
    for label, (t, y_um) in d['fig13'].items():
        ax.plot(t, y_um, lw=0.8, label=label)
    finish_axes(ax, 'time (s)', f'{d["yl"]} (um)', 'Fig. 13 analogue: 10000 rpm, dI 10 um')
    fig14, axes = plt.subplots(1, 2, figsize=(11, 4.2), layout='constrained')
    for ax, p in zip(axes, d['fig14']):
        plots.plot_spectrum(p['f'], p['spectra'], f_rot=p['f_rot'], fmax=600, ax=ax,
                            title=p['title'])
    return [('fig12_time_spectrum.png', fig12), ('fig13_time_clearance.png', fig13),
            ('fig14_spectra.png', fig14)]


def fig15_16(d: dict) -> list:
    fig, axes = plt.subplots(1, 2, figsize=(11, 5), layout='constrained')
    plots.plot_orbits(d['clearance'], title='Fig. 15 analogue: 4000 rpm, dI 10 um', ax=axes[0])
    plots.plot_orbits(d['interference'], title='Fig. 16 analogue: 4000 rpm, C0 4 um',
                      ax=axes[1])
    return [('fig15_16_orbits.png', fig)]


def fig17_19(d: dict) -> list:
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.4), layout='constrained')
    for ax, (x, curves, xlabel, title) in zip(axes, d['panels']):
        for label, (y_um, style) in curves.items():
            ax.plot(x, y_um, style, marker='o', ms=3, label=label)
        finish_axes(ax, xlabel, 'max |displacement| (um)', title, fontsize=7)
    return [('fig17_19_max_amplitude.png', fig)]


def fig22_figure(speeds, rows, shaded, title: str = ''):
    """``fig22``: 0-peak about the mean and peak-to-peak per direction against speed, the
    ranges ``shaded`` ((lo, hi) rpm: the rig's critical ranges) shaded."""
    fig = plots.plot_curves(
        speeds, {f'{k} {a}': [r[f'{key}_{a}_um'] for r in rows]
                 for key, k in (('zero_peak', '0-peak about the mean'),
                                ('p2p', 'peak-to-peak')) for a in 'xy'},
        xlabel='speed (rpm)', ylabel=f'at {rows[0]["probe_station"]} (um)', title=title)
    for lo, hi in shaded:
        fig.axes[0].axvspan(lo, hi, alpha=0.12, color='tab:red')
    return fig


STEPS = {f.__name__: f for f in (fig03_06, fig09_11, fig10, fig12_14, fig15_16, fig17_19)}


def draw(name: str, data: dict, outdir) -> list:
    """Draw step ``name`` of :meth:`FigureSet.run` from its ``data`` into ``outdir``; returns
    the paths written."""
    return [plots.save(fig, outdir / file) for file, fig in STEPS[name](data)]


__all__ = ['plot_campbell', 'fig22_figure', 'draw', 'STEPS']
