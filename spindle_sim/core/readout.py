"""The vibrometer chain of :mod:`.vibrometer` fused in one compiled pass (numba, cached).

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


__all__ = ['chain']
