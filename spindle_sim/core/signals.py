"""Measured-signal analysis (paper Sec. 4): median-averaging filter, fluctuation range, 1X/2X,
rotation-frequency estimate, and model-vs-measurement errors. Pure numpy, SI in and out.

A vibrometer measures displacement from an arbitrary zero, so everything compared here is
invariant to an offset: ranges (peak-to-peak), half-ranges, the 0-peak amplitude about the mean
(the largest distance of a sample from the record's mean) and harmonic amplitudes.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from .analysis import amplitude_spectrum, harmonic_fit


def median_average_filter(x: np.ndarray, window: int = 5) -> np.ndarray:
    """The paper's median-averaging filter, sliding: in each window of ``window`` samples the
    largest and the smallest are dropped and the rest averaged (same length as ``x``; the ends
    use a mirrored signal). ``window`` 1 returns ``x`` unchanged."""
    x = np.asarray(x, dtype=float)
    if not isinstance(window, (int, np.integer)) or window < 1 or window % 2 == 0:
        raise ValueError(f'filter_window={window!r}: allowed odd integers >= 1 (3, 5, 7, ...)')
    if window == 1:
        return x.copy()
    if window < 3 or x.size < window:
        raise ValueError(f'filter_window={window} needs at least {window} samples, got {x.size}')
    h = window // 2
    padded = np.concatenate([x[h:0:-1], x, x[-2:-h - 2:-1]])
    w = np.sort(sliding_window_view(padded, window), axis=1)
    return w[:, 1:-1].mean(axis=1)


def estimate_rotation_frequency(x: np.ndarray, fs: float, fmin: float = 5.0,
                                fmax: float = 2000.0) -> float:
    """The dominant spectral line between ``fmin`` and ``fmax`` (Hz), refined between bins.

    For a spindle the largest line of the displacement is 1X (unbalance, runout); use it when
    the speed of a measured record is not known.
    """
    f, a = amplitude_spectrum(x, fs, 'hann')
    band = (f >= fmin) & (f <= fmax)
    if not band.any():
        raise ValueError(f'no spectral line between {fmin:g} and {fmax:g} Hz (record of '
                         f'{len(x) / fs:g} s at {fs:g} Hz)')
    i = int(np.flatnonzero(band)[np.argmax(a[band])])
    if 0 < i < len(a) - 1 and a[i - 1] > 0 and a[i + 1] > 0:
        la, lb, lc = np.log(a[i - 1]), np.log(a[i]), np.log(a[i + 1])
        d = 0.5 * (la - lc) / (la - 2 * lb + lc)
        return float(f[i] + d * (f[1] - f[0]))
    return float(f[i])


def signal_summary(x: np.ndarray, y: np.ndarray | None, fs: float, f_rot: float | None = None,
                   filter_window: int = 5, orders=(0.5, 1.0, 2.0, 3.0)) -> dict:
    """Range, half-range and harmonics of a displacement record after the median filter (SI).

    Returns {'rotation_frequency', 'rotation_frequency_estimated', 'x': {...}, 'y': {...}|None}.
    """
    xs = median_average_filter(x, filter_window)
    estimated = f_rot is None
    if estimated:
        f_rot = estimate_rotation_frequency(xs, fs)
    out = {'rotation_frequency': float(f_rot), 'rotation_frequency_estimated': estimated,
           'filter_window': filter_window, 'samples': int(len(xs)), 'sample_rate': float(fs)}
    ys = None if y is None else median_average_filter(y, filter_window)
    for name, v in (('x', xs), ('y', ys)):
        if v is None:
            out[name] = None
            continue
        h = harmonic_fit(v, fs, f_rot, orders)
        rng = float(v.max() - v.min())
        mean = float(v.mean())
        out[name] = {'range': rng, 'amplitude': 0.5 * rng,
                     'zero_peak': float(max(v.max() - mean, mean - v.min())),
                     'min': float(v.min()), 'max': float(v.max()),
                     'mean': mean, 'rms': float(np.std(v)),
                     'harmonics': {o: a for o, (a, _) in h.items()},
                     'phases': {o: ph for o, (_, ph) in h.items()}}
    return out


def _err(sim: float, meas: float) -> dict:
    pct = 100.0 * (sim - meas) / meas if meas else math.inf
    return {'sim': sim, 'measured': meas, 'abs_error': sim - meas, 'pct_error': pct}


def compare_summaries(sim: dict, meas: dict) -> dict:
    """Absolute and percentage errors of the simulation against the measurement, per quantity."""
    out = {'rotation_frequency': _err(sim['rotation_frequency'], meas['rotation_frequency'])}
    for axis in ('x', 'y'):
        if sim.get(axis) is None or meas.get(axis) is None:
            continue
        s, m = sim[axis], meas[axis]
        out[f'range_{axis}'] = _err(s['range'], m['range'])
        out[f'amplitude_{axis}'] = _err(s['amplitude'], m['amplitude'])
        if 'zero_peak' in s and 'zero_peak' in m:
            out[f'zero_peak_{axis}'] = _err(s['zero_peak'], m['zero_peak'])
        for o in m['harmonics']:
            if o in s['harmonics']:
                out[f'{o:g}X_{axis}'] = _err(s['harmonics'][o], m['harmonics'][o])
    finite = [abs(v['pct_error']) for k, v in out.items()
              if k != 'rotation_frequency' and math.isfinite(v['pct_error'])]
    out['max_abs_pct_error'] = max(finite) if finite else None
    return out
