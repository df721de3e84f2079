"""Order tracking of a run-up or coast-down: 1X / 2X amplitude and phase against speed, and the
resonance peaks in them as critical speeds.

The shaft angle comes from a speed profile given as knots (t_k, w_k) with w linear between
them (a run-up at constant acceleration is exact): :func:`shaft_angle` integrates it. In each
window of ``revolutions`` shaft turns, :func:`order_track` fits ``c + sum_h a_h cos(h theta) +
b_h sin(h theta)`` by least squares to the samples, so the orders are tracked exactly however
the speed changes inside the window (no resampling); each order's amplitude is
``hypot(a_h, b_h)`` (0-peak) and its phase ``atan2(-b_h, a_h)``: the lag of the response behind
the shaft's angle reference, unwrapped along the run.

:func:`find_critical_speeds`: local maxima of the 1X amplitude against speed that stand at
least ``prominence`` (a ratio) above the lower of the two minima beside them, each with its
half-power (-3 dB) range, the speeds between which the amplitude is above peak / sqrt 2: the
``LO-HI`` ranges ``spindle-sim calibrate --critical-speeds-rpm`` takes.
"""

from __future__ import annotations

import math

import numpy as np


def speed_profile(t: np.ndarray, knots_t, knots_w) -> np.ndarray:
    """w(t) (rad/s), linear between knots, constant outside."""
    return np.interp(t, knots_t, knots_w)


def shaft_angle(t: np.ndarray, knots_t, knots_w) -> np.ndarray:
    """theta(t) = integral of the piecewise-linear w from 0 (rad), exact (trapezoids)."""
    kt = np.asarray(knots_t, dtype=float)
    kw = np.asarray(knots_w, dtype=float)
    if kt[0] > 0.0:
        kt = np.concatenate([[0.0], kt])
        kw = np.concatenate([[kw[0]], kw])
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (kw[1:] + kw[:-1]) * np.diff(kt))])
    i = np.clip(np.searchsorted(kt, t, side='right') - 1, 0, kt.size - 1)
    dt = t - kt[i]
    w0 = kw[i]
    slope = np.zeros_like(dt)
    inner = i < kt.size - 1
    slope[inner] = (kw[i[inner] + 1] - kw[i[inner]]) / (kt[i[inner] + 1] - kt[i[inner]])
    return cum[i] + w0 * dt + 0.5 * slope * dt * dt


def order_track(t: np.ndarray, x: np.ndarray, theta: np.ndarray, speed: np.ndarray,
                orders=(1.0, 2.0), revolutions: float = 20.0, min_speed: float = 5.0) -> dict:
    """Windows of ``revolutions`` turns: {'t', 'speed_rpm', 'amplitude' (orders, W),
    'phase_deg' (orders, W), 'orders'} (SI amplitude, the unit of ``x``)."""
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    turns = theta / (2 * math.pi)
    edges = np.arange(math.floor(turns[0] / revolutions) * revolutions,
                      turns[-1] + revolutions, revolutions)
    idx = np.searchsorted(turns, edges)
    rows_t, rows_w, amps, phs = [], [], [], []
    for a, b in zip(idx[:-1], idx[1:]):
        if b - a < 8 * (2 * len(orders) + 1):
            continue
        w = float(np.mean(speed[a:b]))
        if w < min_speed:
            continue
        th = theta[a:b]
        cols = [np.ones(b - a)]
        for h in orders:
            cols += [np.cos(h * th), np.sin(h * th)]
        coef, *_ = np.linalg.lstsq(np.column_stack(cols), x[a:b], rcond=None)
        rows_t.append(float(np.mean(t[a:b])))
        rows_w.append(w * 30.0 / math.pi)
        amps.append([math.hypot(coef[1 + 2 * k], coef[2 + 2 * k]) for k in range(len(orders))])
        phs.append([math.atan2(-coef[2 + 2 * k], coef[1 + 2 * k]) for k in range(len(orders))])
    if not rows_t:
        raise ValueError('order tracking: no window of the record turns fast enough (the '
                         f'speed stays below {min_speed * 30 / math.pi:.0f} rpm)')
    ph = np.unwrap(np.array(phs).T, axis=1)
    return {'t': np.array(rows_t), 'speed_rpm': np.array(rows_w),
            'amplitude': np.array(amps).T, 'phase_deg': np.degrees(ph), 'orders': tuple(orders)}


def find_critical_speeds(speed_rpm: np.ndarray, amplitude: np.ndarray, phase_deg=None,
                         prominence: float = 1.5, smooth: int = 3) -> list:
    """Resonance peaks of one order's amplitude against speed (module docstring): dicts with
    speed_rpm (parabolic peak), lo_rpm / hi_rpm (half power), amplitude, phase_change_deg
    across the half-power range (about 90 deg at an isolated, lightly damped resonance)."""
    order = np.argsort(speed_rpm)
    s = np.asarray(speed_rpm, dtype=float)[order]
    a = np.asarray(amplitude, dtype=float)[order]
    ph = None if phase_deg is None else np.asarray(phase_deg, dtype=float)[order]
    if smooth > 1 and a.size > smooth:
        k = np.ones(smooth) / smooth
        a = np.convolve(np.pad(a, smooth // 2, mode='edge'), k, mode='valid')
    out = []
    for i in range(1, a.size - 1):
        if not (a[i] > a[i - 1] and a[i] >= a[i + 1]):
            continue
        # the minimum on each side up to a higher peak
        j = i - 1
        lo_min = a[i]
        while j >= 0 and a[j] <= a[i]:
            lo_min = min(lo_min, a[j])
            j -= 1
        j = i + 1
        hi_min = a[i]
        while j < a.size and a[j] <= a[i]:
            hi_min = min(hi_min, a[j])
            j += 1
        base = max(lo_min, hi_min)
        if not a[i] >= prominence * base:
            continue
        half = a[i] / math.sqrt(2.0)
        j = i
        while j > 0 and a[j] > half:
            j -= 1
        lo = s[j] if a[j] > half else s[j] + (half - a[j]) / (a[j + 1] - a[j]) * (s[j + 1] - s[j])
        j = i
        while j < a.size - 1 and a[j] > half:
            j += 1
        hi = s[j] if a[j] > half else s[j - 1] + (a[j - 1] - half) / (a[j - 1] - a[j]) * (
            s[j] - s[j - 1])
        den = a[i - 1] - 2 * a[i] + a[i + 1]
        peak = s[i] + (0.5 * (a[i - 1] - a[i + 1]) / den * (s[i + 1] - s[i - 1]) / 2
                       if den < 0 else 0.0)
        c = {'speed_rpm': float(peak), 'lo_rpm': float(lo), 'hi_rpm': float(hi),
             'amplitude': float(a[i])}
        if ph is not None:
            sel = (s >= lo) & (s <= hi)
            c['phase_change_deg'] = float(np.ptp(ph[sel])) if sel.sum() > 1 else 0.0
        out.append(c)
    return out


def critical_speed_ranges(critical: list) -> str:
    """``LO-HI [LO-HI ...]`` in whole rpm, as ``calibrate --critical-speeds-rpm`` takes them."""
    return ' '.join(f'{math.floor(c["lo_rpm"]):.0f}-{math.ceil(c["hi_rpm"]):.0f}'
                    for c in critical)


__all__ = ['speed_profile', 'shaft_angle', 'order_track', 'find_critical_speeds',
           'critical_speed_ranges']
