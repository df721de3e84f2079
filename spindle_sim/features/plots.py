"""Matplotlib figures (Agg). Each function takes computed data, draws on ``ax`` (or a new
figure when ``ax`` is None) and returns the figure; nothing here computes physics.
"""

from __future__ import annotations

import matplotlib
import numpy as np

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402


def _axes(ax, figsize=(6.0, 4.2)):
    if ax is None:
        fig, ax = plt.subplots(figsize=figsize, layout='constrained')
    return ax.figure, ax


def plot_stiffness_curves(fits_um, curves, *, xlabel, title, marks=None, ax=None):
    """Stiffness (kN/mm) against fit (um), one curve per speed.

    ``curves``: {speed_rpm: stiffness N/m array over fits_um}; ``marks``: optional list of
    (fit_um, stiffness N/m, label) points to annotate (e.g. the paper's values).
    """
    fig, ax = _axes(ax)
    for speed, k in sorted(curves.items()):
        ax.plot(fits_um, [v / 1e6 for v in k], label=f'{speed:g} rpm')
    for x, y, label in marks or ():
        ax.plot([x], [y / 1e6], 'kx')
        ax.annotate(label, (x, y / 1e6), textcoords='offset points', xytext=(4, 4), fontsize=8)
    ax.set_xlabel(xlabel)
    ax.set_ylabel('radial support stiffness (kN/mm)')
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return fig


UM_PER_M = 1e6


def plot_time_series(t, signals, *, title='', ax=None):
    """Displacement (um) against time (s); ``signals``: {label: array in m}."""
    fig, ax = _axes(ax, (8.0, 3.6))
    for label, v in signals.items():
        ax.plot(t, v * UM_PER_M, lw=0.8, label=label)
    ax.set_xlabel('time (s)')
    ax.set_ylabel('displacement (um)')
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def plot_spectrum(f, spectra, *, f_rot=None, fmax=None, title='', ax=None):
    """Amplitude spectra (um) against frequency (Hz); ``spectra``: {label: amplitude in m}.

    With ``f_rot``, the 1X, 2X, ... rotation orders are marked.
    """
    fig, ax = _axes(ax, (8.0, 3.6))
    for label, a in spectra.items():
        ax.plot(f, a * UM_PER_M, lw=0.9, label=label)
    if f_rot:
        top = fmax or f[-1]
        for k in range(1, int(top / f_rot) + 1):
            ax.axvline(k * f_rot, color='0.8', lw=0.6, zorder=0)
            ax.text(k * f_rot, 1.0, f'{k}X', transform=ax.get_xaxis_transform(), fontsize=7,
                    ha='center', va='bottom')
    if fmax:
        ax.set_xlim(0, fmax)
    ax.set_xlabel('frequency (Hz)')
    ax.set_ylabel('amplitude (um)')
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def plot_orbits(orbits, *, title='', ax=None):
    """Axis orbits y against x (um); ``orbits``: {label: (x m, y m)}."""
    fig, ax = _axes(ax, (5.0, 5.0))
    for label, (x, y) in orbits.items():
        ax.plot(x * UM_PER_M, y * UM_PER_M, lw=0.8, label=label)
    ax.set_xlabel('x (um)')
    ax.set_ylabel('y (um)')
    ax.set_aspect('equal', adjustable='datalim')
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def plot_phase_poincare(x, v, px, pv, *, title='', ax=None):
    """Phase trajectory (x um, dx/dt mm/s) with its Poincare points on top."""
    fig, ax = _axes(ax, (5.0, 4.2))
    ax.plot(x * UM_PER_M, v * 1e3, lw=0.5, color='0.6', label='phase trajectory')
    ax.plot(px * UM_PER_M, pv * 1e3, 'r.', ms=4, label='Poincare section')
    ax.set_xlabel('x_r (um)')
    ax.set_ylabel('dx_r/dt (mm/s)')
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def plot_bifurcation(speeds_rpm, points, *, ylabel='y_r at the section (um)', title='',
                     ax=None):
    """Bifurcation diagram: Poincare points (m) of each speed as dots."""
    fig, ax = _axes(ax, (9.0, 4.2))
    for n, p in zip(speeds_rpm, points):
        ax.plot(np.full(len(p), n), np.asarray(p) * UM_PER_M, ',', color='k', alpha=0.6)
    ax.set_xlabel('speed (rpm)')
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    return fig


def plot_curves(x, curves, *, xlabel, ylabel, title='', ax=None, marker='o'):
    """Generic family of curves; ``curves``: {label: y array (already in display units)}."""
    fig, ax = _axes(ax)
    for label, y in curves.items():
        ax.plot(x, y, marker=marker, ms=3, label=label)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def save(fig, path) -> str:
    """Write ``fig`` to ``path`` (PNG), creating the folder; return the path."""
    from pathlib import Path
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, dpi=120)
    plt.close(fig)
    return str(p)
