"""The vibrometer chain of :mod:`.vibrometer` fused in one compiled pass (numba, cached), and
the decimator's FIR stage (:func:`fir_decimate`: numpy's sums, bit for bit).

Kept apart so that importing the vibrometer's settings (the node's parameters, every command
line) does not import numba.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True)
def chain(x, y, angle, table, scale, noise, b, a, zi, resolution, limit, m):
    """The fused chain into ``m`` (2, N); returns the samples clipped. ``table`` empty: no
    runout / speckle; ``noise`` empty: none; ``b`` empty: no low-pass (else ``zi`` (2, L - 1)
    its state, updated); ``resolution`` 0: no quantization; ``limit`` inf: no clipping. Plain
    IEEE operations (no fast-math), in the order of :meth:`Vibrometer.process_steps`."""
    n = x.shape[0]
    size = table.shape[0] - 1
    taps = b.shape[0]
    clipped = 0
    for ch in range(2):
        src = x if ch == 0 else y
        for k in range(n):
            v = src[k]
            if size > 0:
                u = angle[k] * scale
                base = math.floor(u)
                frac = u - base
                i = int(base) % size
                lo = table[i, ch]
                v = v + ((table[i + 1, ch] - lo) * frac + lo)
            if noise.shape[0] > 0:
                v = v + noise[k, ch]
            if taps > 0:
                out = zi[ch, 0] + b[0] * v
                for j in range(taps - 2):
                    zi[ch, j] = zi[ch, j + 1] + v * b[j + 1] - out * a[j + 1]
                zi[ch, taps - 2] = v * b[taps - 1] - out * a[taps - 1]
                v = out
            if resolution > 0.0:
                v = np.rint(v / resolution)
                v *= resolution
            if v > limit or v < -limit:
                clipped += 1
                v = limit if v > limit else -limit
            m[ch, k] = v
    return clipped


@numba.njit(cache=True)
def _block_sum(p, lo, n):
    """numpy's pairwise sum of p[lo:lo + n] for n <= 128: below 8 terms in a row, else in 8
    running sums, their pairs, then the rest in a row."""
    if n < 8:
        res = -0.0
        for i in range(lo, lo + n):
            res += p[i]
        return res
    r0 = p[lo]
    r1 = p[lo + 1]
    r2 = p[lo + 2]
    r3 = p[lo + 3]
    r4 = p[lo + 4]
    r5 = p[lo + 5]
    r6 = p[lo + 6]
    r7 = p[lo + 7]
    i = 8
    end = n - n % 8
    while i < end:
        r0 += p[lo + i]
        r1 += p[lo + i + 1]
        r2 += p[lo + i + 2]
        r3 += p[lo + i + 3]
        r4 += p[lo + i + 4]
        r5 += p[lo + i + 5]
        r6 += p[lo + i + 6]
        r7 += p[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += p[lo + i]
        i += 1
    return res


@numba.njit(cache=True)
def _pairwise(p, n, st_lo, st_n, st_k, vals):
    """numpy's pairwise sum of p[:n] (its contiguous add.reduce: up to 128 terms
    :func:`_block_sum`, above that the two halves cut at a multiple of 8, each summed so), so
    that the result is numpy's bit for bit. The halving walked with an explicit stack
    (``st_*``, ``vals``: 64 entries; numba's cache does not keep recursive functions)."""
    if n <= 128:
        return _block_sum(p, 0, n)
    top = 0
    st_lo[0] = 0
    st_n[0] = n
    st_k[0] = 0
    nv = 0
    while top >= 0:
        lo = st_lo[top]
        m = st_n[top]
        if m <= 128:
            vals[nv] = _block_sum(p, lo, m)
            nv += 1
            top -= 1
            continue
        h = m // 2
        h -= h % 8
        k = st_k[top]
        if k == 0:                      # the left half next
            st_k[top] = 1
            top += 1
            st_lo[top] = lo
            st_n[top] = h
            st_k[top] = 0
        elif k == 1:                    # then the right half
            st_k[top] = 2
            top += 1
            st_lo[top] = lo + h
            st_n[top] = m - h
            st_k[top] = 0
        else:                           # both done: left + right
            nv -= 1
            vals[nv - 1] = vals[nv - 1] + vals[nv]
            top -= 1
    return vals[0]


@numba.njit(cache=True)
def fir_decimate(xb, taps, s0, factor, count, out):
    """out[ch, j] = sum_i xb[ch, s0 + j factor + i] taps[i] (i < len(taps)), for each channel
    and j < count: one FIR decimation stage's outputs, each the product of its window and the
    taps summed as numpy sums it (``np.sum(win * taps, axis=1)``), bit for bit; plain IEEE
    operations (no fast-math)."""
    L = taps.shape[0]
    p = np.empty(L)
    st_lo = np.empty(64, dtype=np.int64)
    st_n = np.empty(64, dtype=np.int64)
    st_k = np.empty(64, dtype=np.int64)
    vals = np.empty(64)
    for ch in range(xb.shape[0]):
        for j in range(count):
            base = s0 + j * factor
            for i in range(L):
                p[i] = xb[ch, base + i] * taps[i]
            out[ch, j] = 0.0 + _pairwise(p, L, st_lo, st_n, st_k, vals)


__all__ = ['chain', 'fir_decimate']
