"""Envelope analysis of a displacement record (the bearing-defect detector of condition
monitoring: Randall & Antoni, Rolling element bearing diagnostics -- a tutorial).

1. Band-pass around a structural resonance that the defect's pulses ring (a zero-phase
   Butterworth, :func:`bandpass`). :func:`choose_band` takes the model's natural frequencies
   above ``3 x`` the highest defect frequency (so that the pulses' sidebands fit) and keeps the
   one whose band holds the most power in the record: the resonance the record shows most
   (without a model resonance there, the record's own band of most power).
2. Envelope: the magnitude of the analytic signal (Hilbert transform), mean removed.
3. Envelope spectrum: Hann-windowed amplitude spectrum of the envelope (:func:`envelope_spectrum`).
4. Matches (:func:`match_frequencies`): for every characteristic frequency F and harmonic k
   below the band's width, the
   largest line within ``k F (1 +- tolerance)``, and its height over the median of the spectrum
   in ``k F (1 +- 0.2)`` (the local floor, the window itself left out). A match is a local
   maximum at least ``threshold_db`` over that floor.
"""

from __future__ import annotations

import math

import numpy as np


def bandpass(x: np.ndarray, fs: float, band: tuple, order: int = 4) -> np.ndarray:
    """Zero-phase Butterworth band-pass of ``x`` (sosfiltfilt) to ``band`` = (lo, hi) Hz."""
    from scipy.signal import butter, sosfiltfilt
    lo, hi = float(band[0]), float(band[1])
    if not (0.0 < lo < hi < 0.5 * fs):
        raise ValueError(f'band={lo:g}-{hi:g} Hz: allowed 0 < low < high < {0.5 * fs:g} Hz '
                         '(half the sample rate)')
    sos = butter(order, [lo, hi], 'bandpass', fs=fs, output='sos')
    return sosfiltfilt(sos, np.asarray(x, dtype=float) - np.mean(x))


def envelope(x: np.ndarray) -> np.ndarray:
    """|analytic signal| of ``x``, mean removed."""
    from scipy.signal import hilbert
    e = np.abs(hilbert(x))
    return e - e.mean()


def envelope_spectrum(x: np.ndarray, fs: float, band: tuple) -> tuple:
    """(f Hz, amplitude) of the envelope of ``x`` band-passed to ``band`` (module docstring);
    the amplitude is in ``x``'s unit (0-peak of each envelope line)."""
    e = envelope(bandpass(x, fs, band))
    w = np.hanning(e.size)
    amp = np.abs(np.fft.rfft(e * w)) * 2.0 / w.sum()
    return np.fft.rfftfreq(e.size, 1.0 / fs), amp


def choose_band(x: np.ndarray, fs: float, resonances, f_min: float, width: float,
                f_max: float | None = None) -> tuple:
    """((lo, hi), centre, table, source) for the resonance in [f_min, f_max] whose band of
    ``width`` holds the most power of ``x`` (Welch PSD); without a resonance there (a stiff
    model, measured data), the band of the record's own spectrum with the most power
    (centres a quarter width apart): ``source`` 'model' or 'record'. ValueError when the band
    does not fit below f_max."""
    from scipy.signal import welch
    f_max = min(f_max or math.inf, 0.45 * fs)
    if f_min + width > f_max:
        raise ValueError(f'a band of {width:g} Hz above {f_min:.0f} Hz (3x the highest defect '
                         f'frequency) does not fit below {f_max:.0f} Hz; give --band LO-HI')
    cands = sorted({round(float(r), 1) for r in resonances
                    if f_min + 0.5 * width <= r <= f_max - 0.5 * width})
    source = 'model'
    if not cands:
        cands = list(np.arange(f_min + 0.5 * width, f_max - 0.5 * width + 1e-9, 0.25 * width))
        source = 'record'
    f, p = welch(np.asarray(x, dtype=float) - np.mean(x), fs, nperseg=min(4096, len(x)))
    df = f[1] - f[0]
    table = []
    for c in cands:
        sel = (f >= c - 0.5 * width) & (f <= c + 0.5 * width)
        table.append((float(c), float(p[sel].sum() * df)))
    centre = max(table, key=lambda r: r[1])[0]
    return (centre - 0.5 * width, centre + 0.5 * width), centre, table, source


def match_frequencies(f: np.ndarray, amp: np.ndarray, targets: dict, harmonics: int = 3,
                      tolerance: float = 0.01, threshold_db: float = 15.0,
                      f_max: float | None = None) -> list:
    """Lines of the envelope spectrum at the ``targets`` ({name: Hz}) and their harmonics
    up to ``f_max`` (the band's width: the envelope of a band-passed signal holds nothing
    faithful above it).

    One dict per (name, harmonic): expected and found Hz, error (%), amplitude, height over
    the local floor (dB) and ``match`` (a local maximum at least ``threshold_db`` high);
    sorted by height, strongest first."""
    out = []
    df = f[1] - f[0]
    for name, f0 in targets.items():
        if not f0 > 0:
            continue
        for k in range(1, harmonics + 1):
            fk = k * f0
            if fk * (1 + 0.2) >= f[-1] or (f_max is not None and fk > f_max):
                break
            win = (f >= fk * (1 - tolerance) - 0.5 * df) & (f <= fk * (1 + tolerance) + 0.5 * df)
            near = (f >= 0.8 * fk) & (f <= 1.2 * fk) & ~win
            if not win.any() or not near.any():
                continue
            i = np.flatnonzero(win)[np.argmax(amp[win])]
            floor = float(np.median(amp[near]))
            peak = float(amp[i])
            local_max = 0 < i < amp.size - 1 and amp[i] >= amp[i - 1] and amp[i] >= amp[i + 1]
            # the line's centre from the three bins around it (parabolic interpolation)
            fi = f[i]
            if local_max and amp[i - 1] > 0 and amp[i + 1] > 0:
                a, b, c = np.log(amp[i - 1]), np.log(amp[i]), np.log(amp[i + 1])
                den = a - 2 * b + c
                if den < 0:
                    fi = f[i] + 0.5 * (a - c) / den * df
            height = 20 * math.log10(peak / floor) if floor > 0 else math.inf
            out.append({'name': name, 'harmonic': k, 'expected_hz': fk, 'found_hz': float(fi),
                        'error_pct': 100.0 * (fi - fk) / fk, 'amplitude': peak,
                        'height_db': height,
                        'match': bool(local_max and height >= threshold_db)})
    out.sort(key=lambda m: -m['height_db'])
    return out


__all__ = ['bandpass', 'envelope', 'envelope_spectrum', 'choose_band', 'match_frequencies']
