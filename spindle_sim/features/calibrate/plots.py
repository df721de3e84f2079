"""Figures of ``calibrate`` (matplotlib Agg): measured against calibrated features over speed,
the calibrated model's Campbell diagram with the critical ranges, the spectra of the first
records. They draw what :mod:`.compute` and the core computed; nothing here computes physics.
"""

from __future__ import annotations

from ..figures.plots import plot_campbell
from ..plots import finish_axes, plt   # plt with the Agg backend


def amplitude_figure(summary: dict, targets) -> object:
    """1X and 2X amplitude against speed: measured (open) and calibrated (dashed), per axis;
    the held-out speeds marked grey."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), layout='constrained')
    rows = summary['residuals'] + summary['holdout']
    held = [t.speed_rpm for t in targets if t.holdout]
    for ax, feat in zip(axes, ('amplitude_1x', 'amplitude_2x')):
        for axis, style in (('x', 'o'), ('y', 's'), ('max', 'D')):
            sel = sorted((r for r in rows if r['feature'] == feat and r['axis'] == axis),
                         key=lambda r: r['speed_rpm'])
            if not sel:
                continue
            n = [r['speed_rpm'] for r in sel]
            ax.plot(n, [r['measured'] for r in sel], style, mfc='none', label=f'measured {axis}')
            ax.plot(n, [r['model'] for r in sel], style + '--', ms=3, label=f'calibrated {axis}')
        for h in held:
            ax.axvline(h, color='0.7', lw=0.8)
        finish_axes(ax, 'speed (rpm)' + (' (grey: held out)' if held else ''),
                    f'{feat.replace("_", " ")} (um)',
                    legend=bool(ax.get_legend_handles_labels()[0]), fontsize=7)
    return fig


def campbell_figure(campbell: dict, res: dict) -> object:
    """The calibrated model's Campbell diagram (``campbell``: the core's result), each critical
    range shaded green where met, red where missed, the model's crossing dashed."""
    fig = plot_campbell(campbell, title='calibrated: ' + ', '.join(
        f'{n} {v["value"]:.4g}' for n, v in res['fitted'].items()))
    ax = fig.axes[0]
    for r in res['critical']:
        ax.axvspan(r['low_rpm'], r['high_rpm'], color='tab:green' if r['met'] else 'tab:red',
                   alpha=0.15, zorder=0)
        if r['model_rpm'] is not None:
            ax.axvline(r['model_rpm'], color='k', lw=0.6, ls='--')
    return fig


def spectra_figure(spectra: list) -> object:
    """One panel per record of :func:`.compute.spectra`: measured and calibrated spectra."""
    fig, axes = plt.subplots(len(spectra), 1, figsize=(9, 2.6 * len(spectra)),
                             layout='constrained', squeeze=False)
    for ax, s in zip(axes[:, 0], spectra):
        for label, f, a in s['curves']:
            ax.plot(f, a, lw=0.8, label=label)
        ax.set_xlim(0, s['fmax'])
        ax.set_title(s['title'], fontsize=9)
        ax.set_ylabel('um')
        ax.legend(fontsize=7)
    axes[-1, 0].set_xlabel('frequency (Hz)')
    return fig


__all__ = ['amplitude_figure', 'campbell_figure', 'spectra_figure']
