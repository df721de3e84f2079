"""The measuring half of the engine: what the vibrometer makes of the integrated samples.

Per chunk: the probe's displacement (relative to its position at rest) through the vibrometer
model, the decimated stream, a ring buffer of the latest samples (spectra and diagnostics),
once-per-revolution points of the true motion (its class) and the extent of the true motion.
:meth:`Measurement.snapshot` computes what ``/diagnostics`` reports from the latest samples.
"""

from __future__ import annotations

import collections
import math
import threading

import numpy as np

from ..core import analysis
from ..core.vibrometer import Decimator, Vibrometer
from . import settings as S
from .integrator import probe_velocity, probe_xy

DIAG_WINDOW_S = 1.0            # /diagnostics amplitudes over the last second of samples
POINCARE_KEEP = 64             # once-per-revolution points kept for the motion class
SETTLE_REVS = 100              # revolutions after a change before the class is trusted
HARMONIC_SAMPLES = 20000       # samples per harmonic fit on /diagnostics at most


class Ring:
    """The last ``capacity`` samples of a (C, N) stream."""

    def __init__(self, channels: int, capacity: int):
        self.buf = np.zeros((channels, capacity))
        self.pos = 0
        self.count = 0
        self.lock = threading.Lock()

    def write(self, block: np.ndarray) -> None:
        cap = self.buf.shape[1]
        n = block.shape[1]
        with self.lock:
            if n >= cap:
                self.buf[:] = block[:, n - cap:]
                self.pos = 0
            else:
                end = self.pos + n
                if end <= cap:
                    self.buf[:, self.pos:end] = block
                else:
                    k = cap - self.pos
                    self.buf[:, self.pos:] = block[:, :k]
                    self.buf[:, :n - k] = block[:, k:]
                self.pos = end % cap
            self.count += n

    def latest(self, n: int, end: int | None = None) -> np.ndarray:
        """Copy of min(n, available) samples ending at stream index ``end`` (1 = the first
        sample written; default: the newest), oldest first."""
        with self.lock:
            cap = self.buf.shape[1]
            skip = 0 if end is None else max(0, self.count - int(end))
            n = max(0, min(n, self.count - skip, cap - skip))
            stop = (self.pos - skip) % cap
            start = (stop - n) % cap
            if n == 0:
                return self.buf[:, :0].copy()
            if start < stop or stop == 0:
                return self.buf[:, start:start + n].copy()
            return np.concatenate([self.buf[:, start:], self.buf[:, :stop]], axis=1)


class Measurement:
    """Vibrometer, decimation, ring buffer, Poincare points; one thread feeds it, any thread
    may call :meth:`snapshot`."""

    def __init__(self, values: dict, rotor, station: str, reference: np.ndarray,
                 chunk_samples: int):
        self.values = dict(values)
        self.rotor = rotor
        self.station = station
        self.reference = reference
        self.fs = float(values['sample_rate_hz'])
        self.vib = Vibrometer(S.vibrometer_config(values))
        Vibrometer.compile()       # (numba; not in the middle of the run, holding the GIL)
        self.decim = Decimator(int(round(self.fs / values['decimated_rate_hz'])), self.fs,
                               first_index=1)
        self.wide = Decimator(int(round(self.fs / values['wideband_rate_hz'])), self.fs,
                              first_index=1)
        # the longest window plus the chunk measured ahead of publishing
        cap = max(int(self.fs * DIAG_WINDOW_S), int(S.SPEC['spectrum_size'].high)) + \
            chunk_samples
        self.ring = Ring(2, cap)
        self.angles = Ring(1, cap)              # shaft angle (mod 2 pi) of every sample
        self.lock = threading.Lock()
        self.poincare = collections.deque(maxlen=POINCARE_KEEP)
        self._extent = collections.deque(maxlen=256)      # (last index, min xy, max xy)
        self._poincare_epoch = -1
        self._revs_since_change = 0
        self._prev = None                       # (abs angle, state row) of the last sample
        self._window = (None, None, None)
        self.clipped = 0

    def apply(self, changes: dict) -> None:
        self.values.update(changes)
        if any(k.startswith('vibrometer.') for k in changes):
            self.vib = self.vib.reconfigured(S.vibrometer_config(self.values))

    def measure(self, blk) -> None:
        """Fill ``blk.meas`` (2, N) m, ``blk.dec_k`` / ``blk.dec`` (decimated indices and
        values), and the ring, Poincare points and extents."""
        n = blk.states.shape[0]
        # (2, N) contiguous: the probe's columns of the states are a strided view, on which
        # min / max and the vibrometer's filters run ~10x slower
        true_xy = np.ascontiguousarray(probe_xy(blk, self.rotor, self.station).T)
        blk.meas = self.vib.process(true_xy[0] - self.reference[0],
                                    true_xy[1] - self.reference[1], blk.angles)
        blk.dec_k, blk.dec = self.decim.process(blk.meas)
        blk.ready = blk.dec_k + self.decim.delay    # input index that completes each output
        blk.wide_k, blk.wide = self.wide.process(blk.meas)
        blk.wide_ready = blk.wide_k + self.wide.delay
        self.clipped = self.vib.clipped
        self.ring.write(blk.meas)
        self.angles.write(np.mod(blk.angles, 2 * math.pi)[None, :])
        self._poincare(blk)
        with self.lock:
            self._extent.append((blk.first + n - 1, true_xy.min(axis=1), true_xy.max(axis=1)))

    def spectrum(self, end: int):
        """(amplitude um (2, K), bin spacing Hz) of the window ending at sample ``end``, both
        axes in one FFT with the window cached, as :func:`analysis.amplitude_spectrum`; None
        before a whole window exists."""
        size = int(self.values['spectrum_size'])
        xy = self.ring.latest(size, end)
        if xy.shape[1] < size:
            return None
        key = (self.values['spectrum_window'], size)
        if self._window[0] != key:
            from scipy.signal import get_window
            w = get_window(key[0], size, fftbins=True)
            self._window = (key, w, 2.0 / w.sum() * 1e6)        # amplitude in um
        _, w, scale = self._window
        xy -= xy.mean(axis=1, keepdims=True)
        xy *= w
        amp = np.abs(np.fft.rfft(xy, axis=1))
        amp *= scale
        amp[:, 0] *= 0.5
        return amp, self.fs / size

    def harmonics(self, end: int, speed_rpm: float, orders=(1, 2)):
        """{order: (amplitude m (2,), phase rad (2,))} of the measured x, y over the last
        DIAG_WINDOW_S up to sample ``end``, by least squares on the shaft angle theta:
        x = a + sum A_o cos(o theta - phase_o) (phase: how far the o-th peak lags the shaft's
        zero angle). None when there is nothing to fit (standstill, less than two turns)."""
        f_rot = speed_rpm / 60.0
        n = int(self.fs * DIAG_WINDOW_S)
        xy = self.ring.latest(n, end)
        th = self.angles.latest(n, end)[0]
        if f_rot <= 0 or xy.shape[1] < 2 * self.fs / f_rot or th.size != xy.shape[1]:
            return None
        stride = max(1, -(-xy.shape[1] // HARMONIC_SAMPLES))
        xy, th = xy[:, ::stride], th[::stride]
        cols = [np.ones_like(th)]
        for o in orders:
            cols += [np.cos(o * th), np.sin(o * th)]
        coef, *_ = np.linalg.lstsq(np.column_stack(cols), xy.T, rcond=None)
        out = {}
        for i, o in enumerate(orders):
            c, s_ = coef[1 + 2 * i], coef[2 + 2 * i]          # (2,) each: x, y
            out[o] = (np.hypot(c, s_), np.arctan2(s_, c))
        return out

    def snapshot(self, end: int, speed_rpm: float, steady: bool) -> dict:
        """Amplitudes (measured p-p, 1X / 2X, true p-p) over the last second up to sample
        ``end`` and the motion class. NaN where there is nothing to say (standstill)."""
        with self.lock:
            pts = np.array(self.poincare)
            revs = self._revs_since_change
            extent = list(self._extent)
        n = int(self.fs * DIAG_WINDOW_S)
        xy = self.ring.latest(n, end)
        s = {'window_s': xy.shape[1] / self.fs,
             'p2p': np.ptp(xy, axis=1) if xy.shape[1] else np.zeros(2)}
        recent = [e for e in extent if end - n < e[0] <= end]
        s['true_p2p'] = (np.max([e[2] for e in recent], axis=0) -
                         np.min([e[1] for e in recent], axis=0)) if recent else np.zeros(2)
        f_rot = speed_rpm / 60.0
        s['h1'] = s['h2'] = (math.nan, math.nan)
        if steady and f_rot > 0 and xy.shape[1] >= 2 * self.fs / f_rot:
            # least squares on at most HARMONIC_SAMPLES samples (every stride-th: the fit is
            # exact for any sampling), so the GIL is never held for long
            stride = max(1, -(-xy.shape[1] // HARMONIC_SAMPLES))
            sub = xy[:, ::stride]
            fits = [analysis.harmonics(sub[i], self.fs / stride, f_rot, (1.0, 2.0))
                    for i in (0, 1)]
            s['h1'] = (fits[0][1.0], fits[1][1.0])
            s['h2'] = (fits[0][2.0], fits[1][2.0])
        s['motion'] = self._motion(speed_rpm, steady, pts, revs, float(np.max(s['true_p2p'])))
        return s

    @staticmethod
    def _motion(speed_rpm, steady, pts, revs, size) -> str:
        if speed_rpm < 1.0:
            return 'standstill'
        if not steady:
            return 'ramping'
        if len(pts) < 2 * analysis.MAX_PERIOD + 2:
            return f'settling ({len(pts)} revolutions)'
        label = analysis.classify(pts, size).label
        return label + (' (settling)' if revs < SETTLE_REVS else '')

    def _poincare(self, blk) -> None:
        """Once-per-revolution rotor states (x, y, vx / w, vy / w) at the probe, linearly
        interpolated."""
        two_pi = 2 * math.pi
        if blk.epoch != self._poincare_epoch or not blk.steady:
            with self.lock:
                self.poincare.clear()
                self._revs_since_change = 0
            self._poincare_epoch = blk.epoch if blk.steady else -1
        prev = self._prev
        ang = blk.rev0 * two_pi + blk.angles
        st = blk.states
        self._prev = (ang[-1], st[-1].copy())
        if not blk.steady or blk.omega1 <= 0.0 or prev is None:
            return
        # sections at the angles 2 pi k crossed since the previous block's last sample
        targets = np.arange(math.floor(prev[0] / two_pi) - 1,
                            math.floor(ang[-1] / two_pi) + 2) * two_pi
        targets = targets[(targets > prev[0]) & (targets <= ang[-1])]
        if targets.size == 0:
            return
        idx = np.searchsorted(ang, targets)                 # first sample at or past it
        rows = np.array([_lerp(prev[0], prev[1], ang[0], st[0], a) if i == 0 else
                         _lerp(ang[i - 1], st[i - 1], ang[i], st[i], a)
                         for i, a in zip(idx.tolist(), targets.tolist())])
        pos = rows[:, :2] if blk.columns is not None else self.rotor.probe(rows, self.station)
        vel = probe_velocity(blk, rows, self.rotor, self.station)
        w = blk.omega1
        pts = np.column_stack([pos, vel / w])
        with self.lock:
            self.poincare.extend(pts)
            self._revs_since_change += pts.shape[0]


def _lerp(a0, s0, a1, s1, a):
    f = (a - a0) / (a1 - a0)
    return s0 + (s1 - s0) * f


__all__ = ['Measurement', 'Ring', 'DIAG_WINDOW_S']
