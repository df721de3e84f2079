"""The sweep-only figures: the two-panel bifurcation diagram and the fit map's two panels
(matplotlib Agg through :mod:`spindle_sim.features.plots`; each returns the figure)."""

from __future__ import annotations

from .. import plots


def bifurcation_figure(speeds_rpm, points_y, max_x_um, max_y_um, *, title):
    """Section points of y against speed above, max |x|, |y| (um) against speed below."""
    fig, axes = plots.plt.subplots(2, 1, figsize=(9, 7), layout='constrained', sharex=True)
    plots.plot_bifurcation(speeds_rpm, points_y, ax=axes[0], title=title)
    plots.plot_curves(speeds_rpm, {'x': max_x_um, 'y': max_y_um},
                      xlabel='speed (rpm)', ylabel='max |displacement| (um)', ax=axes[1],
                      marker=None)
    return fig


def fitmap_figure(rows, speed_rpm):
    """Max |x|, |y| (um) of the fit map's rows at ``speed_rpm``: against interference per
    clearance (left), against clearance per interference (right), one curve per unbalance."""
    fig, axes = plots.plt.subplots(1, 2, figsize=(11, 4.2), layout='constrained')
    sel = [r for r in rows if r['speed_rpm'] == speed_rpm]
    by_c = {}
    by_i = {}
    for r in sel:
        tag = f'{r["unbalance_gmm"]:g} g mm'
        by_c.setdefault((r['clearance_um'], tag), []).append(r)
        by_i.setdefault((r['interference_um'], tag), []).append(r)
    for (c, tag), rs in sorted(by_c.items()):
        xs = [r['interference_um'] for r in rs]
        for d, style in (('x', '--'), ('y', '-')):
            axes[0].plot(xs, [r[f'max_abs_{d}_um'] for r in rs], style, marker='o', ms=3,
                         label=f'C0 {c:g} um {d} {tag}')
    for (i, tag), rs in sorted(by_i.items()):
        xs = [r['clearance_um'] for r in rs]
        for d, style in (('x', '--'), ('y', '-')):
            axes[1].plot(xs, [r[f'max_abs_{d}_um'] for r in rs], style, marker='o', ms=3,
                         label=f'dI {i:g} um {d} {tag}')
    for ax, xl in ((axes[0], 'interference fit (um)'), (axes[1], 'clearance fit C0 (um)')):
        ax.set_xlabel(xl)
        ax.set_ylabel('max |displacement| (um)')
        ax.set_title(f'{speed_rpm:g} rpm')
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=6)
    return fig
