"""What a laser vibrometer aimed at the shaft end records: a seeded, block-wise sensor model.

The paper measures with a Polytec OFV-505 sensor head and an OFV-5000 Xtra controller, the
displacement output sampled at 100 kHz by a HIOKI MR8847 recorder (reading notes, "The
vibrometer"). A displacement decoder counts interference fringes (one per lambda/2 = 316.4 nm of
target motion for a HeNe laser) and interpolates between them to nanometres. On a rotating shaft
the measurement differs from the true motion in the ways this module models, in this order:

    measured = true displacement
               + runout       once per revolution, the track's eccentricity (a rotating vector)
               + speckle      pseudo-vibration at 1X and its harmonics (per beam)
               + noise        white, one-sided amplitude spectral density ``noise_density``
             -> low-pass      decoder / recorder anti-alias filter, Butterworth, ``bandwidth``
             -> quantization  to steps of ``resolution``
             -> clipping      to +-``range`` (the analog output's full scale)

Runout and speckle are phase-locked to the shaft angle that the caller passes with every sample
(the same angle that carries the unbalance), so they land exactly on 1X and its harmonics, as on a
real rotor: a spectrum cannot tell them from vibration, only a runout compensation could.

Default values and why (all SI here; the ROS node exposes them in um, nm, pm/sqrt(Hz)):

* ``runout`` 0.25 um at 1X (0.5 um total indicated runout): the ground track at the shaft end of
  a P4-class spindle; ISO 492 allows the inner ring alone a few um, a track ground in place after
  assembly is better. The x and y beams see the same eccentric circle, 90 degrees apart.
* ``speckle`` 0.03 um at 1X, order h with 0.03/h um, orders 1-10: speckle pseudo-vibration of a
  rough, non-retroreflective rotating surface repeats every revolution (the same speckle pattern
  returns with the same surface patch: Rothberg and Halkon) and its harmonics fall off with order;
  the level is an assumption of a few tens of nm, below the runout, with a random phase per beam
  and order.
* ``noise_density`` 100 pm/sqrt(Hz): white displacement noise of a rough rotating target, well
  above the sub-pm/sqrt(Hz) floor that decoders reach on cooperative (retro-reflective) targets;
  about 14 nm rms after the 20 kHz low-pass.
* ``bandwidth`` 20 kHz, 4th-order Butterworth: the decoder's own bandwidth is far above the
  sampling rate; what shapes the 100 kHz record is the low-pass in front of the recorder, which
  must stay well below the 50 kHz Nyquist frequency.
* ``resolution`` 1 nm: the notes' "interpolate to nm resolution" of the fringe decoder.
* ``range`` +-50 um: a decoder scale of 5 um/V into the recorder's +-10 V input; covers the
  paper's largest reported amplitudes (~26 um) with margin.

Every part has an ``enable_*`` switch; with all off the output is the input, bit for bit.
Blocks may have any length: the filter state, the noise generator and the angle-locked parts
carry over, so processing a signal in blocks gives exactly the same samples as one long call.

The chain runs fused in one compiled pass (:func:`.readout.chain`: table look-up,
noise, the transfer-function low-pass, quantization, clipping per sample, the same operations
in the same order as the numpy / scipy steps, so bit for bit the same samples; tested) wherever
the low-pass is in transfer-function form or off; the first block (the filter's start at rest)
and the second-order-section filters run the numpy / scipy steps
(:meth:`Vibrometer.process_steps`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

from .params import check_range

HENE_HALF_WAVELENGTH = 316.4e-9      # m per counted fringe (632.8 nm / 2)


@dataclass(frozen=True)
class VibrometerConfig:
    """Sensor settings, SI (m, Hz, m/sqrt(Hz)); see the module docstring for the defaults."""

    sample_rate: float = 100e3          # Hz
    runout: float = 0.25e-6             # m, 1X amplitude of the track's eccentricity
    speckle: float = 0.03e-6            # m, 1X amplitude of speckle; order h gets speckle / h
    harmonics: int = 10                 # speckle orders 1 .. harmonics
    noise_density: float = 100e-12      # m / sqrt(Hz), one-sided amplitude spectral density
    bandwidth: float = 20e3             # Hz, -3 dB point of the low-pass
    filter_order: int = 4               # Butterworth order of the low-pass
    resolution: float = 1e-9            # m, quantization step
    range: float = 50e-6                # m, output clipped to +-range
    seed: int = 0                       # phases of runout and speckle, and the noise sequence
    enable_runout: bool = True
    enable_speckle: bool = True
    enable_noise: bool = True
    enable_lowpass: bool = True
    enable_quantization: bool = True
    enable_clipping: bool = True

    def ideal(self) -> 'VibrometerConfig':
        """The same settings with every part switched off: output = true displacement."""
        return replace(self, **{f.name: False for f in fields(self)
                                if f.name.startswith('enable_')})

    @property
    def noise_rms(self) -> float:
        """Standard deviation (m) of the white noise per sample, before the low-pass."""
        return self.noise_density * math.sqrt(0.5 * self.sample_rate)

    def validate(self) -> 'VibrometerConfig':
        """Raise ValueError naming the first setting outside its allowed range."""
        check_range('sample_rate', self.sample_rate, 1.0, math.inf, 'Hz')
        check_range('runout', self.runout, 0.0, 1e-3, 'm')
        check_range('speckle', self.speckle, 0.0, 1e-3, 'm')
        check_range('harmonics', self.harmonics, 1, 1000)
        check_range('noise_density', self.noise_density, 0.0, 1e-6, 'm/sqrt(Hz)')
        check_range('bandwidth', self.bandwidth, 1e-6 * self.sample_rate,
                    0.45 * self.sample_rate, 'Hz')
        check_range('filter_order', self.filter_order, 1, 8)
        check_range('resolution', self.resolution, 0.0, 1e-3, 'm')
        check_range('range', self.range, 1e-9, 1.0, 'm')
        if int(self.harmonics) != self.harmonics or int(self.filter_order) != self.filter_order:
            raise ValueError(f'harmonics={self.harmonics!r} and filter_order='
                             f'{self.filter_order!r} must be integers')
        return self


class Vibrometer:
    """Two-beam (x, y) vibrometer; :meth:`process` turns true displacement into a record."""

    TABLE = 16384               # intervals per revolution of the runout / speckle table

    def __init__(self, config: VibrometerConfig = VibrometerConfig()):
        self.config = config.validate()
        c = config
        phases = np.random.default_rng([c.seed, 0]).uniform(0.0, 2 * math.pi,
                                                            size=1 + 2 * c.harmonics)
        self._runout = c.runout * complex(math.cos(phases[0]), math.sin(phases[0]))
        orders = np.arange(1, c.harmonics + 1)
        # speckle coefficients c[axis, h-1] = (speckle / h) e^(i theta): Horner in e^(i angle)
        self._speckle = (c.speckle / orders) * np.exp(1j * phases[1:].reshape(2, c.harmonics))
        self._noise = np.random.default_rng([c.seed, 1])
        from scipy.signal import butter        # (scipy.signal: ~70 MB, only when used)
        self._sos = butter(c.filter_order, c.bandwidth, fs=c.sample_rate, output='sos')
        # transfer-function form is 3x faster on short blocks and accurate while the poles
        # stay well inside the unit circle; second-order sections otherwise
        self._ba = (butter(c.filter_order, c.bandwidth, fs=c.sample_rate)
                    if c.filter_order <= 4 and c.bandwidth >= 0.02 * c.sample_rate else None)
        self._zi = None
        self._table = None
        self.samples = 0          # samples processed since construction / reset
        self.clipped = 0          # samples (per axis, summed) clipped in the last block

    def reset(self) -> None:
        """Restart: filter state, noise sequence and counters as after construction."""
        self.__init__(self.config)

    def reconfigured(self, config: VibrometerConfig) -> 'Vibrometer':
        """A vibrometer with new settings that keeps the low-pass state when its design is
        unchanged (so a change of, e.g., the runout does not restart the filter)."""
        new = Vibrometer(config)
        old = self.config
        same_filter = (old.filter_order, old.bandwidth, old.sample_rate) == (
            config.filter_order, config.bandwidth, config.sample_rate)
        if same_filter and old.enable_lowpass and config.enable_lowpass:
            new._zi = None if self._zi is None else self._zi.copy()
        if old.seed == config.seed:
            new._noise = self._noise
        new.samples = self.samples
        return new

    def phase_locked_exact(self, angle: np.ndarray) -> np.ndarray:
        """Runout plus speckle (2, N), m, at shaft angles ``angle`` (rad), summed directly."""
        c = self.config
        angle = np.asarray(angle, dtype=float)
        out = np.zeros((2, angle.size))
        if c.enable_speckle and c.speckle > 0.0:
            orders = np.arange(1, c.harmonics + 1)
            z = np.exp(1j * np.multiply.outer(orders, angle))          # (H, N)
            out += (self._speckle @ z).real
        if c.enable_runout and c.runout > 0.0:
            z = self._runout * np.exp(1j * angle)
            out[0] += z.real
            out[1] += z.imag
        return out

    def phase_locked(self, angle: np.ndarray) -> np.ndarray:
        """Runout plus speckle (2, N), m, at shaft angles ``angle`` (rad), as enabled.

        Both depend on the angle only: they are tabulated once over a revolution
        (:attr:`TABLE` intervals, linear interpolation, error below 1e-13 m for the defaults)
        rather than summed per sample.
        """
        if self._table is None:         # (TABLE + 1, 2): rows gather faster than columns
            grid = np.arange(self.TABLE + 1) * (2 * math.pi / self.TABLE)
            self._table = np.ascontiguousarray(self.phase_locked_exact(grid).T)
        u = np.asarray(angle, dtype=float) * (self.TABLE / (2 * math.pi))
        base = np.floor(u)
        frac = u - base
        i = base.astype(np.int64)
        i %= self.TABLE
        lo = self._table.take(i, axis=0)
        hi = self._table.take(i + 1, axis=0)
        hi -= lo
        hi *= frac[:, None]
        hi += lo
        return hi.T

    def _lowpass(self, m: np.ndarray) -> np.ndarray:
        from scipy.signal import lfilter, lfilter_zi, sosfilt, sosfilt_zi
        if self._zi is None:            # start at rest on the first sample: no start transient
            zi = sosfilt_zi(self._sos) if self._ba is None else lfilter_zi(*self._ba)
            self._zi = zi[..., None, :] * m[:, :1] if self._ba is None else (
                zi[None, :] * m[:, :1])
        if self._ba is None:
            out, self._zi = sosfilt(self._sos, m, axis=-1, zi=self._zi)
        else:
            out, self._zi = lfilter(*self._ba, m, axis=-1, zi=self._zi)
        return out

    def process(self, x: np.ndarray, y: np.ndarray, angle: np.ndarray) -> np.ndarray:
        """Measured (2, N) record, m, from true displacement x, y (m) and shaft angle (rad)."""
        x = np.asarray(x, dtype=float)
        n = x.size
        if np.shape(y) != (n,) or np.shape(angle) != (n,):
            raise ValueError(f'x, y and angle must have the same length, got {n}, '
                             f'{np.size(y)}, {np.size(angle)}')
        c = self.config
        lowpass = c.enable_lowpass
        if n == 0 or (lowpass and (self._ba is None or self._zi is None)):
            return self.process_steps(x, y, angle)
        locked = (c.enable_runout and c.runout > 0) or (c.enable_speckle and c.speckle > 0)
        if locked and self._table is None:
            self.phase_locked(np.zeros(1))                   # makes the table
        noisy = c.enable_noise and c.noise_density > 0.0
        if noisy:
            noise = self._noise.standard_normal((n, 2))
            noise *= c.noise_rms
        else:
            noise = _NO_NOISE
        b, a = self._ba if lowpass else (_NO_TAPS, _NO_TAPS)
        if lowpass:
            self._zi = np.ascontiguousarray(self._zi)          # (one compiled signature)
        from .readout import chain
        m = np.empty((2, n))
        self.clipped = chain(x, np.asarray(y, dtype=float), np.asarray(angle, dtype=float),
                              self._table if locked else _NO_TABLE, self.TABLE / (2 * math.pi),
                              noise, b, a, self._zi if lowpass else _NO_ZI,
                              c.resolution if c.enable_quantization else 0.0,
                              c.range if c.enable_clipping else math.inf, m)
        self.samples += n
        return m

    @staticmethod
    def compile() -> None:
        """Load (or compile, after an install: seconds) the fused chain now, on a dummy sample
        with the argument types of :meth:`process`, rather than at a run's second block (the
        engine calls it before its first block)."""
        from .readout import chain
        one = np.zeros(1)
        chain(one, one, one, _NO_TABLE, 1.0, _NO_NOISE, _NO_TAPS, _NO_TAPS, _NO_ZI, 0.0,
              math.inf, np.empty((2, 1)))
        _fir_compile()

    def process_steps(self, x: np.ndarray, y: np.ndarray, angle: np.ndarray) -> np.ndarray:
        """:meth:`process` step by step with numpy / scipy (the definition of the chain)."""
        x = np.asarray(x, dtype=float)
        n = x.size
        c = self.config
        m = np.empty((2, n))
        m[0] = x
        m[1] = y
        if n == 0:
            return m
        if (c.enable_runout and c.runout > 0) or (c.enable_speckle and c.speckle > 0):
            m += self.phase_locked(np.asarray(angle, dtype=float))
        if c.enable_noise and c.noise_density > 0.0:
            # (N, 2) fills sample by sample: blocks concatenate to the same sequence
            noise = self._noise.standard_normal((n, 2))
            noise *= c.noise_rms
            m += noise.T
        if c.enable_lowpass:
            m = self._lowpass(m)
        if c.enable_quantization and c.resolution > 0.0:
            np.round(m / c.resolution, out=m)
            m *= c.resolution
        self.clipped = 0
        if c.enable_clipping:
            over = np.abs(m) > c.range
            self.clipped = int(np.count_nonzero(over))
            if self.clipped:
                np.clip(m, -c.range, c.range, out=m)
        self.samples += n
        return m


_NO_NOISE = np.zeros((0, 2))
_NO_TAPS = np.zeros(0)
_NO_TABLE = np.zeros((0, 2))
_NO_ZI = np.zeros((2, 0))


def _fir_compile() -> None:
    """Load (or compile) the decimator's compiled stage (:meth:`Vibrometer.compile` calls it)."""
    from .readout import fir_decimate
    fir_decimate(np.zeros((2, 1)), np.zeros(1), 0, 1, 1, np.empty((2, 1)))


class _FirStage:
    """One FIR decimation stage on a stream with global sample indices (see Decimator)."""

    def __init__(self, taps: np.ndarray, factor: int, channels: int, first_index: int):
        self.taps = taps[::-1].copy()           # reversed once: a window dotted with it convolves
        self.factor = factor
        self.delay = (taps.size - 1) // 2
        self.channels = channels
        self._hist = None
        self._next_in = first_index
        self._next_out = -(-first_index // factor) * factor

    def process(self, block: np.ndarray):
        n = block.shape[1]
        L = self.taps.size
        if self._hist is None:
            self._hist = np.repeat(block[:, :1], L - 1, axis=1)
        xb = np.concatenate([self._hist, block], axis=1) if L > 1 else block
        a = self._next_in
        first = self._next_out
        last = a + n - 1 - self.delay                # newest output whose window is complete
        count = (last - first) // self.factor + 1 if last >= first else 0
        s0 = first + self.delay - a                  # window xb[s : s + L] ends at input k+delay
        out = np.empty((self.channels, count))
        if count:
            xb = np.ascontiguousarray(xb)
            # windows xb[ch, s0 + j M : s0 + j M + L], j < count, each dotted with the taps:
            # the products summed as numpy's per-row pairwise sum of ``win * taps`` (compiled,
            # bit for bit): each output depends on its own window only (a BLAS dot may regroup
            # sums with the batch size), so blocks give bit-identical outputs to one long call
            from .readout import fir_decimate
            fir_decimate(xb, self.taps, s0, self.factor, count, out)
        self._hist = xb[:, xb.shape[1] - (L - 1):]
        self._next_in += n
        self._next_out = first + count * self.factor
        return first, count, out


class Decimator:
    """Anti-aliased integer-factor decimation of a multi-channel stream, block by block.

    Linear-phase FIR stages (Kaiser windows; ``factor`` split into stages of at most 10): the
    result is flat to 0.4 of the output rate ``fd = fs / factor`` and every band that would alias
    into [0, 0.4 fd] is at least ``attenuation_db`` down (the last stage: from 0.6 fd; earlier
    stages: from their output rate minus 0.4 fd). Output sample ``k`` (a global input index, a
    multiple of ``factor``) is the filtered signal *centred* on input ``k``: the FIR delays
    (:attr:`delay` input samples in all) are compensated in the index, so decimated samples line
    up in time with the input. Output ``k`` is produced once input ``k + delay`` has arrived. The
    history before the first input sample is that sample held constant (no start transient for
    a signal at rest). Blocks of any length give exactly the outputs of one long call.
    """

    MAX_STAGE = 10

    def __init__(self, factor: int, fs: float, channels: int = 2, first_index: int = 0,
                 attenuation_db: float = 80.0):
        if int(factor) != factor or factor < 1:
            raise ValueError(f'decimation factor={factor!r} must be an integer >= 1')
        self.factor = int(factor)
        self.fs = float(fs)
        self.channels = int(channels)
        fd = self.fs / self.factor
        self._stages = []
        self._next = int(first_index)           # factor 1 only: index of the next sample
        rate, scale, index, delay = self.fs, 1, int(first_index), 0
        split = self._split(self.factor)
        for i, m in enumerate(split):
            out_rate = rate / m
            final = i == len(split) - 1
            stop = 0.6 * fd if final else out_rate - 0.4 * fd
            from scipy.signal import firwin, kaiserord
            numtaps, beta = kaiserord(attenuation_db, (stop - 0.4 * fd) / (0.5 * rate))
            numtaps |= 1                        # odd: an integer delay
            taps = firwin(numtaps, 0.5 * (stop + 0.4 * fd), window=('kaiser', beta), fs=rate)
            # stage i works on indices in units of the previous stages' factor
            self._stages.append(_FirStage(taps, m, self.channels, -(-index // scale)))
            delay += scale * (numtaps - 1) // 2
            rate, scale = out_rate, scale * m
        self.delay = delay

    @classmethod
    def _split(cls, factor: int) -> list:
        """Stage factors, largest first, each <= MAX_STAGE (a prime above it: one stage)."""
        stages, rest = [], factor
        while rest > 1:
            m = next((d for d in range(min(rest, cls.MAX_STAGE), 1, -1) if rest % d == 0), rest)
            stages.append(m)
            rest //= m
        return stages

    @property
    def next_output_index(self) -> int:
        """Global input index of the next decimated sample."""
        if not self._stages:
            return self._next
        return self._stages[-1]._next_out * self.factor // self._stages[-1].factor

    def process(self, block: np.ndarray):
        """Feed (C, N) input; returns (indices (K,), values (C, K)) of the outputs now ready."""
        block = np.asarray(block, dtype=float)
        if block.ndim != 2 or block.shape[0] != self.channels:
            raise ValueError(f'block must be ({self.channels}, N), got {block.shape}')
        if not self._stages:                    # factor 1
            ks = np.arange(block.shape[1], dtype=np.int64) + self._next
            self._next += block.shape[1]
            return ks, block.copy()
        x = block
        first = 0
        for st in self._stages:
            if x.shape[1] == 0:
                break
            first, _, x = st.process(x)
        # ``first`` is in units of the last stage's input; convert to global input indices
        unit = self.factor // self._stages[-1].factor
        ks = (first + np.arange(x.shape[1], dtype=np.int64) * self._stages[-1].factor) * unit
        return ks, x


__all__ = ['VibrometerConfig', 'Vibrometer', 'Decimator', 'HENE_HALF_WAVELENGTH']
