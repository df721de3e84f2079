"""Maps over the fit-design grid, the sensitivity of the amplitude to each fit, and the
recommended fit window. Pure numpy on the table's rows (um, rpm).

**Criterion (stated in every summary).** For a metric amplitude a(n, C0, dI) (default
``max_x``: the maximum |x_r|, the paper's Figs. 17-19 quantity in the direction without the
gravity sag, from which the paper drew its 4-6 um conclusion), a fit *window* is a rectangle of
grid values ``window_clearance_um`` wide in C0 and ``window_interference_um`` wide in dI (a
tolerance band the fits may land anywhere in). For each window:

- **worst-case amplitude** A = max of a over the window's fits and over every speed of the grid;
- **sensitivity** S = max over speeds of (max - min of a over the window's fits): how much the
  vibration can change when the fits move inside the window;
- diverged points make a window ineligible; the fraction of period-1 points is reported.

The recommended window has the smallest S among the windows whose A is within ``tolerance``
(default 10 %) of the lowest A (lowest worst-case amplitude first, then smallest sensitivity);
ties go to the lower A, then the smaller fits. Scored alongside for comparison: the window of
lowest A, the window of smallest S alone and the window of smallest speed-averaged spread (the
paper's own argument, "the changes of clearance fit values in this range have the minimal
influence on vibration", made at single speeds), and the paper's 4-6 um clearance window.
Sensitivities per fit are central differences (one-sided at the edges) of a along each fit, in
um of amplitude per um of fit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

METRICS = {
    'max_x': 'maximum |x_r| (um)',
    'max_y': 'maximum |y_r| (um, with the gravity sag)',
    'max_xy': 'larger of maximum |x_r|, |y_r| (um)',
    'p2p': 'orbit range: larger peak-to-peak of x_r, y_r (um)',
    '1x': 'larger 1X amplitude of x_r, y_r (um)',
}
PAPER_WINDOW_UM = (4.0, 6.0)
MOTION_CODES = {'diverged': -1, 'quasi-periodic/chaotic': 0}     # period-n -> n


@dataclass(frozen=True)
class DesignMaps:
    """The table as arrays (S speeds, C clearances, I interferences)."""

    speeds_rpm: np.ndarray
    clearances_um: np.ndarray
    interferences_um: np.ndarray
    fields: dict            # column -> (S, C, I) float
    motion: np.ndarray      # (S, C, I) int: n for period-n, 0 chaotic, -1 diverged
    unsure: np.ndarray      # (S, C, I) bool

    def metric(self, name: str) -> np.ndarray:
        """(S, C, I) amplitude of ``name`` (see METRICS), NaN where diverged."""
        f = self.fields
        if name == 'max_x':
            return f['max_abs_x_um']
        if name == 'max_y':
            return f['max_abs_y_um']
        if name == 'max_xy':
            return np.fmax(f['max_abs_x_um'], f['max_abs_y_um'])
        if name == 'p2p':
            return np.fmax(f['p2p_x_um'], f['p2p_y_um'])
        if name == '1x':
            return np.fmax(f['amp_1x_x_um'], f['amp_1x_y_um'])
        raise ValueError(f'--metric={name!r}: allowed {", ".join(METRICS)}')


def build_maps(grid, rows) -> DesignMaps:
    """Arrays of the table ``rows`` (grid order or any order) over ``grid``."""
    shape = grid.shape
    cols = ('max_abs_x_um', 'max_abs_y_um', 'p2p_x_um', 'p2p_y_um', 'zero_peak_x_um',
            'zero_peak_y_um', 'amp_1x_x_um', 'amp_1x_y_um')
    fields = {c: np.full(shape, np.nan) for c in cols}
    motion = np.full(shape, -1, dtype=int)
    unsure = np.ones(shape, dtype=bool)
    for r in rows:
        idx = grid.index((r['speed_rpm'], r['clearance_um'], r['interference_um']))
        for c in cols:
            fields[c][idx] = r[c]
        motion[idx] = r['period'] if r['period'] else MOTION_CODES.get(r['motion'], -1)
        unsure[idx] = r['unsure']
    return DesignMaps(np.array(grid.speeds_rpm), np.array(grid.clearances_um),
                      np.array(grid.interferences_um), fields, motion, unsure)


def sensitivity(a: np.ndarray, clearances, interferences) -> tuple:
    """(da/dC0, da/dI), each (S, C, I), um per um; zero along an axis of one value."""
    def grad(axis, x):
        if len(x) < 2:
            return np.zeros_like(a)
        return np.gradient(a, np.asarray(x, dtype=float), axis=axis)
    return grad(1, clearances), grad(2, interferences)


def band_edges(n_speeds: int, bands: int) -> list:
    """Index ranges [(lo, hi)] splitting the speeds into ``bands`` contiguous bands."""
    bands = max(1, min(int(bands), n_speeds))
    parts = np.array_split(np.arange(n_speeds), bands)
    return [(int(p[0]), int(p[-1]) + 1) for p in parts]


def _windows(values, width):
    """Index ranges [j0, j1] (inclusive) spanning ``width`` (the whole axis if shorter)."""
    v = np.asarray(values, dtype=float)
    if v[-1] - v[0] < width - 1e-9:
        return [(0, len(v) - 1)]
    out = []
    for j0 in range(len(v)):
        j1 = int(np.searchsorted(v, v[j0] + width - 1e-9))
        if j1 < len(v):
            out.append((j0, j1))
    return out


def _score(a, motion, jc, ji):
    sub = a[:, jc[0]:jc[1] + 1, ji[0]:ji[1] + 1]
    mot = motion[:, jc[0]:jc[1] + 1, ji[0]:ji[1] + 1]
    ok = not (np.any(np.isnan(sub)) or np.any(mot < 0))
    flat = sub.reshape(sub.shape[0], -1)
    worst = float(np.max(flat)) if ok else math.inf
    per_speed = np.max(flat, axis=1) - np.min(flat, axis=1)
    spread = float(np.max(per_speed)) if ok else math.inf
    mean_spread = float(np.mean(per_speed)) if ok else math.inf
    return worst, spread, float(np.mean(mot == 1)), mean_spread


def _window_dict(maps, jc, ji, worst, spread, p1, mean_spread, a, dadc, dadi):
    c, i = maps.clearances_um, maps.interferences_um
    sl = (slice(None), slice(jc[0], jc[1] + 1), slice(ji[0], ji[1] + 1))
    return {'clearance_um': [float(c[jc[0]]), float(c[jc[1]])],
            'interference_um': [float(i[ji[0]]), float(i[ji[1]])],
            'worst_case_amplitude_um': worst, 'sensitivity_um': spread,
            'mean_sensitivity_um': mean_spread,
            'max_abs_slope_clearance_um_per_um': float(np.nanmax(np.abs(dadc[sl]))),
            'max_abs_slope_interference_um_per_um': float(np.nanmax(np.abs(dadi[sl]))),
            'worst_case_speed_rpm': float(maps.speeds_rpm[int(np.nanargmax(
                np.nanmax(a[sl].reshape(a.shape[0], -1), axis=1)))]),
            'period1_fraction': p1}


def recommend_args_check(window_clearance_um, window_interference_um, tolerance,
                         min_clearance_um) -> None:
    """ValueError naming the flag of a bad recommendation parameter."""
    for name, v in (('--window-clearance-um', window_clearance_um),
                    ('--window-interference-um', window_interference_um),
                    ('--tolerance', tolerance), ('--min-clearance-um', min_clearance_um)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
            raise ValueError(f'{name}={v!r}: must be a number >= 0')


def recommend(maps: DesignMaps, metric: str = 'max_x', window_clearance_um: float = 2.0,
              window_interference_um: float = 4.0, tolerance: float = 0.10,
              min_clearance_um: float = 0.0) -> dict:
    """The recommended fit window and its criterion (see the module docstring)."""
    recommend_args_check(window_clearance_um, window_interference_um, tolerance,
                         min_clearance_um)
    a = maps.metric(metric)
    dadc, dadi = sensitivity(a, maps.clearances_um, maps.interferences_um)
    cw = [w for w in _windows(maps.clearances_um, window_clearance_um)
          if maps.clearances_um[w[0]] >= min_clearance_um - 1e-9]
    if not cw:
        raise ValueError(f'--min-clearance-um={min_clearance_um:g}: no clearance window of '
                         f'{window_clearance_um:g} um left in the grid')
    iw = _windows(maps.interferences_um, window_interference_um)
    scored = []
    for jc in cw:
        for ji in iw:
            scored.append(_score(a, maps.motion, jc, ji) + (jc, ji))
    finite = [s for s in scored if math.isfinite(s[0])]
    if not finite:
        raise ValueError('every fit window holds a diverged point: no recommendation')
    best_a = min(s[0] for s in finite)
    eligible = [s for s in finite if s[0] <= (1 + tolerance) * best_a + 1e-12]
    rec = min(eligible, key=lambda s: (s[1], s[0], s[4], s[5]))
    least = min(finite, key=lambda s: (s[1], s[0], s[4], s[5]))
    lowest = min(finite, key=lambda s: (s[0], s[1], s[4], s[5]))
    on_average = min(finite, key=lambda s: (s[3], s[0], s[4], s[5]))
    out = {
        'metric': metric, 'metric_description': METRICS[metric],
        'criterion': (
            f'window {window_clearance_um:g} um wide in C0 and {window_interference_um:g} um in '
            f'dI; worst-case amplitude A = max of {metric} over the window and all '
            f'{len(maps.speeds_rpm)} speeds ({maps.speeds_rpm[0]:g}-{maps.speeds_rpm[-1]:g} '
            f'rpm); sensitivity S = max over speeds of the spread (max - min) of {metric} '
            f'inside the window; recommended: smallest S among windows with A within '
            f'{100 * tolerance:g} % of the lowest A'
            + (f', C0 >= {min_clearance_um:g} um' if min_clearance_um > 0 else '')),
        'recommended': _window_dict(maps, *rec[4:], *rec[:4], a, dadc, dadi),
        'lowest_worst_case': _window_dict(maps, *lowest[4:], *lowest[:4], a, dadc, dadi),
        'least_sensitive': _window_dict(maps, *least[4:], *least[:4], a, dadc, dadi),
        'least_sensitive_on_average': _window_dict(maps, *on_average[4:], *on_average[:4], a,
                                                   dadc, dadi),
        'windows_scored': len(scored),
    }
    paper = _paper_window(maps, a, dadc, dadi, iw)
    if paper:
        out['paper_window'] = paper
    return out


def _paper_window(maps, a, dadc, dadi, iw):
    c = maps.clearances_um
    lo, hi = PAPER_WINDOW_UM
    j0 = np.flatnonzero(np.isclose(c, lo))
    j1 = np.flatnonzero(np.isclose(c, hi))
    if not (j0.size and j1.size):
        return None
    jc = (int(j0[0]), int(j1[0]))
    best = min((_score(a, maps.motion, jc, ji) + (ji,) for ji in iw),
               key=lambda s: (s[0], s[1], s[4]))
    d = _window_dict(maps, jc, best[4], *best[:4], a, dadc, dadi)
    d['note'] = "the paper's 4-6 um clearance window, with its best interference window"
    return d


def fit_sensitivity(maps: DesignMaps, metric: str = 'max_x') -> dict:
    """Summary of |da/dC0| and |da/dI| over the grid: which fit the vibration follows."""
    a = maps.metric(metric)
    dadc, dadi = sensitivity(a, maps.clearances_um, maps.interferences_um)
    out = {}
    for name, d, n in (('clearance', dadc, len(maps.clearances_um)),
                       ('interference', dadi, len(maps.interferences_um))):
        v = np.abs(d) if n > 1 else np.full_like(d, np.nan)
        out[name] = {'mean_um_per_um': _nan(np.nanmean(v)) if n > 1 else None,
                     'median_um_per_um': _nan(np.nanmedian(v)) if n > 1 else None,
                     'max_um_per_um': _nan(np.nanmax(v)) if n > 1 else None}
    cm, im = out['clearance']['mean_um_per_um'], out['interference']['mean_um_per_um']
    out['clearance_to_interference_ratio'] = (cm / im if cm is not None and im else None)
    return out


def worst_over_speeds(a: np.ndarray, lo: int = 0, hi: int | None = None) -> np.ndarray:
    """(C, I) maximum of ``a`` over speeds lo..hi-1 (NaN where any point diverged)."""
    sub = a[lo:hi]
    return np.where(np.any(np.isnan(sub), axis=0), np.nan, np.max(sub, axis=0))


def motion_counts(maps: DesignMaps) -> dict:
    m = maps.motion
    out = {'period-1': int(np.sum(m == 1)),
           'period-n (n>1)': int(np.sum(m > 1)),
           'quasi-periodic/chaotic': int(np.sum(m == 0)),
           'diverged': int(np.sum(m < 0)),
           'unsure': int(np.sum(maps.unsure & (m >= 0)))}
    return out


def _nan(v):
    v = float(v)
    return None if math.isnan(v) else v


__all__ = ['DesignMaps', 'METRICS', 'PAPER_WINDOW_UM', 'build_maps', 'sensitivity',
           'band_edges', 'recommend', 'fit_sensitivity', 'worst_over_speeds', 'motion_counts']
