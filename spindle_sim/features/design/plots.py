"""Fit-design figures (matplotlib Agg): heat maps over the fits per speed band, amplitude
against clearance and against interference (the paper's Figs. 17-18), sensitivity, motion map,
recommended window. Each ``plot_*`` function draws on ``ax`` (a new figure when None) and
returns the figure; :func:`draw_all` writes the PNG set of a run.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.colors import BoundaryNorm, ListedColormap  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

from .. import plots as base  # noqa: E402
from . import recommend as rc  # noqa: E402

WINDOW_STYLES = {'recommended': ('k', '-'), 'paper_window': ('tab:red', '--'),
                 'least_sensitive': ('tab:blue', ':'),
                 'least_sensitive_on_average': ('w', '-.')}
WINDOW_LABELS = {'recommended': 'recommended', 'paper_window': 'paper 4-6 um',
                 'least_sensitive': 'least sensitive',
                 'least_sensitive_on_average': 'least sensitive on average'}


def _axes(ax, figsize=(6.0, 4.4)):
    if ax is None:
        fig, ax = plt.subplots(figsize=figsize, layout='constrained')
    return ax.figure, ax


def _edges(v):
    v = np.asarray(v, dtype=float)
    if v.size == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def plot_fit_map(clearances_um, interferences_um, values, *, title='', cbar_label='',
                 windows=None, vmin=None, vmax=None, cmap='viridis', colorbar=True, ax=None):
    """Heat map of ``values`` (C, I) over clearance (x axis) and interference (y axis).

    ``windows``: {name: {'clearance_um': [lo, hi], 'interference_um': [lo, hi]}} drawn as
    rectangles (styles in WINDOW_STYLES).
    """
    fig, ax = _axes(ax)
    ce, ie = _edges(clearances_um), _edges(interferences_um)
    mesh = ax.pcolormesh(ce, ie, np.asarray(values, dtype=float).T, cmap=cmap, vmin=vmin,
                         vmax=vmax, shading='flat')
    if colorbar:
        fig.colorbar(mesh, ax=ax, label=cbar_label)
    dc = np.diff(ce).min() / 2
    di = np.diff(ie).min() / 2
    for name, w in (windows or {}).items():
        color, ls = WINDOW_STYLES.get(name, ('w', '-'))
        (c0, c1), (i0, i1) = w['clearance_um'], w['interference_um']
        ax.add_patch(Rectangle((c0 - dc, i0 - di), c1 - c0 + 2 * dc, i1 - i0 + 2 * di,
                               fill=False, ec=color, ls=ls, lw=2,
                               label=WINDOW_LABELS.get(name, name)))
    if windows:
        ax.legend(fontsize=7, loc='upper center', bbox_to_anchor=(0.5, -0.14), ncol=2,
                  frameon=False)
    ax.set_xlabel('clearance fit C0 (um)')
    ax.set_ylabel('interference fit dI (um)')
    ax.set_title(title, fontsize=9)
    return fig


def plot_amplitude_curves(x, curves, *, xlabel, title='', ylabel='maximum amplitude (um)',
                          ax=None):
    """The paper's Figs. 17-18 style: ``curves`` {label: (x-direction, y-direction)} drawn
    dashed (x) and solid (y) in one colour per label."""
    fig, ax = _axes(ax)
    for k, (label, (vx, vy)) in enumerate(curves.items()):
        color = f'C{k % 10}'
        ax.plot(x, vx, '--', color=color, marker='o', ms=3, label=f'{label} x')
        ax.plot(x, vy, '-', color=color, marker='s', ms=3, label=f'{label} y')
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=6, ncol=2)
    return fig


MOTION_CLASSES = ((-1, 'diverged', '0.2'), (0, 'quasi-periodic/chaotic', 'tab:red'),
                  (1, 'period-1', 'tab:green'), (2, 'period-2', 'gold'),
                  (3, 'period-3..8', 'tab:orange'))


def plot_motion_map(speeds_rpm, clearances_um, motion, unsure=None, *, title='', ax=None):
    """Motion class over speed (x) and clearance (y) at one interference; unsure hatched."""
    fig, ax = _axes(ax, (7.5, 4.2))
    m = np.asarray(motion).copy()
    m[m > 3] = 3
    cmap = ListedColormap([c for _, _, c in MOTION_CLASSES])
    norm = BoundaryNorm([-1.5, -0.5, 0.5, 1.5, 2.5, 3.5], cmap.N)
    se, ce = _edges(speeds_rpm), _edges(clearances_um)
    ax.pcolormesh(se, ce, m.T, cmap=cmap, norm=norm, shading='flat')
    if unsure is not None:
        js, jc = np.nonzero(np.asarray(unsure) & (np.asarray(motion) >= 0))
        ax.plot(np.asarray(speeds_rpm)[js], np.asarray(clearances_um)[jc], 'kx', ms=4,
                label='unsure')
    for code, label, color in MOTION_CLASSES:
        ax.plot([], [], 's', color=color, label=label)
    ax.legend(fontsize=7, loc='upper left', bbox_to_anchor=(1.0, 1.0))
    ax.set_xlabel('speed (rpm)')
    ax.set_ylabel('clearance fit C0 (um)')
    ax.set_title(title, fontsize=9)
    return fig


def _nearest(values, target):
    values = np.asarray(values, dtype=float)
    return int(np.argmin(np.abs(values - target)))


def _pick(values, targets):
    idx = []
    for t in targets:
        j = _nearest(values, t)
        if j not in idx:
            idx.append(j)
    return idx


def draw_all(maps, rec, outdir, metric='max_x', bands=4) -> list:
    """Write the PNG set of a run into ``outdir``; returns the paths."""
    out = Path(outdir)
    files = []
    S = len(maps.speeds_rpm)
    edges = rc.band_edges(S, bands)
    c, i, n = maps.clearances_um, maps.interferences_um, maps.speeds_rpm

    # 1. heat maps per speed band, x and y
    fig, axes = plt.subplots(2, len(edges), figsize=(3.6 * len(edges) + 1, 6.4),
                             layout='constrained', squeeze=False)
    for row, (field, label) in enumerate((('max_abs_x_um', 'max |x_r|'),
                                          ('max_abs_y_um', 'max |y_r|'))):
        maps_row = [rc.worst_over_speeds(maps.fields[field], lo, hi) for lo, hi in edges]
        finite = np.concatenate([m[np.isfinite(m)] for m in maps_row] + [np.zeros(1)])
        vmax = float(finite.max()) or 1.0
        for col, ((lo, hi), m) in enumerate(zip(edges, maps_row)):
            plot_fit_map(c, i, m, vmin=0.0, vmax=vmax, colorbar=col == len(edges) - 1,
                         cbar_label=f'worst-case {label} (um)',
                         title=f'{label}, {n[lo]:g}-{n[hi - 1]:g} rpm', ax=axes[row, col])
    fig.suptitle('worst-case maximum amplitude per speed band', fontsize=10)
    files.append(base.save(fig, out / 'heatmaps.png'))

    # 2-3. the paper's Figs. 18 (against clearance) and 17 (against interference)
    speed_idx = _pick(n, [4500.0, 10000.0])
    for name, xs, other, fix_axis, xl, targets in (
            ('amplitude_vs_clearance.png', c, i, 2, 'clearance fit C0 (um)',
             [4.0, 10.0, 22.0, 2.0]),
            ('amplitude_vs_interference.png', i, c, 1, 'interference fit dI (um)',
             [2.0, 4.0, 8.0, 12.0])):
        fig, axes = plt.subplots(1, len(speed_idx) + 1, figsize=(5.2 * (len(speed_idx) + 1), 4.2),
                                 layout='constrained', squeeze=False)
        fixed = _pick(other, targets)
        for col, s in enumerate(speed_idx + [None]):
            curves = {}
            for j in fixed:
                def sel(field, j=j, s=s):
                    a = maps.fields[field]
                    a = (rc.worst_over_speeds(a) if s is None else a[s])
                    return a[:, j] if fix_axis == 2 else a[j, :]
                tag = f'dI {other[j]:g}' if fix_axis == 2 else f'C0 {other[j]:g}'
                curves[tag] = (sel('max_abs_x_um'), sel('max_abs_y_um'))
            when = 'worst case over all speeds' if s is None else f'{n[s]:g} rpm'
            plot_amplitude_curves(xs, curves, xlabel=xl, title=when, ax=axes[0, col])
        files.append(base.save(fig, out / name))

    # 4. sensitivity to each fit
    a = maps.metric(metric)
    dadc, dadi = rc.sensitivity(a, c, i)
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.4), layout='constrained')
    wc = rc.worst_over_speeds(np.abs(dadc))
    wi = rc.worst_over_speeds(np.abs(dadi))
    vmax = float(np.nanmax(np.concatenate([wc.ravel(), wi.ravel(), [1e-12]])))
    plot_fit_map(c, i, wc, vmin=0, vmax=vmax, cmap='magma', colorbar=False,
                 title=f'worst-case |d {metric} / d C0| over speeds', ax=axes[0])
    plot_fit_map(c, i, wi, vmin=0, vmax=vmax, cmap='magma', cbar_label='um per um',
                 title=f'worst-case |d {metric} / d dI| over speeds', ax=axes[1])
    ax = axes[2]
    ax.plot(c, np.nanmean(np.nanmax(np.abs(dadc), axis=0), axis=1), 'o-', ms=3,
            label='|d/dC0|, worst over speeds, mean over dI')
    ax.plot(c, np.nanmean(np.nanmean(np.abs(dadc), axis=0), axis=1), 's--', ms=3,
            label='|d/dC0|, mean over speeds and dI')
    ax.plot(c, np.nanmean(np.nanmax(np.abs(dadi), axis=0), axis=1), '^-', ms=3,
            label='|d/ddI|, worst over speeds, mean over dI')
    ax.set_xlabel('clearance fit C0 (um)')
    ax.set_ylabel(f'sensitivity of {metric} (um per um)')
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title('sensitivity against clearance', fontsize=9)
    files.append(base.save(fig, out / 'sensitivity.png'))

    # 5. recommendation
    windows = {k: rec[k] for k in ('least_sensitive_on_average', 'least_sensitive',
                                   'paper_window', 'recommended') if k in rec}
    r = rec['recommended']
    fig = plot_fit_map(c, i, rc.worst_over_speeds(a), windows=windows,
                       cbar_label=f'worst-case {metric} over all speeds (um)',
                       title=f'recommended C0 {r["clearance_um"][0]:g}-{r["clearance_um"][1]:g}'
                             f' um, dI {r["interference_um"][0]:g}-'
                             f'{r["interference_um"][1]:g} um ({metric})')
    files.append(base.save(fig, out / 'recommendation.png'))

    # 6. motion classes at the interference nearest 10 um
    j = _nearest(i, 10.0)
    fig = plot_motion_map(n, c, maps.motion[:, :, j], maps.unsure[:, :, j],
                          title=f'motion class, dI {i[j]:g} um')
    files.append(base.save(fig, out / 'motion.png'))
    return files


__all__ = ['plot_fit_map', 'plot_amplitude_curves', 'plot_motion_map', 'draw_all']
