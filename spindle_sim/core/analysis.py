"""Vibration analysis (paper Section 3): spectra, harmonics, orbits, Poincare sections, motion
classification, bifurcation diagrams and fit sweeps. Pure functions on arrays, SI in and out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from . import dynamics as dyn
from .params import RPM, OperatingPoint, SpindleModel

WINDOWS = ('hann', 'flattop', 'boxcar')


# --- spectra ----------------------------------------------------------------------------------
def amplitude_spectrum(x: np.ndarray, fs: float, window: str = 'hann'):
    """Single-sided amplitude spectrum (same unit as ``x``), mean removed.

    The window's coherent gain is divided out, so a sinusoid of amplitude A shows a peak of A
    (exactly with 'flattop', to within the scalloping loss with 'hann'). Returns (f Hz, amp).
    """
    if window not in WINDOWS:
        raise ValueError(f'window={window!r}: allowed {", ".join(WINDOWS)}')
    x = np.asarray(x, dtype=float)
    n = x.size
    if n < 8:
        raise ValueError(f'spectrum needs at least 8 samples, got {n}')
    from scipy.signal import get_window
    w = get_window(window, n, fftbins=True)
    X = np.fft.rfft((x - x.mean()) * w)
    amp = np.abs(X) * 2.0 / w.sum()
    amp[0] *= 0.5
    return np.fft.rfftfreq(n, 1.0 / fs), amp


class HarmonicFit:
    """Least-squares fit of the order x f_rot components of signals of ``length`` samples,
    fed in pieces (:meth:`add`) in order: memory independent of the length.

    As :func:`harmonic_fit`: the signals' tail is cut to a whole number of the slowest
    component's periods (the earlier samples are skipped as they come), all orders fitted
    jointly (mean, cos, sin per order) by normal equations; phases refer to the first sample.
    Several channels (columns of a 2-D piece) share the design matrix. Harmonics come from
    one complex exponential of the common base frequency raised to integer powers.
    """

    CHUNK = 1 << 16

    def __init__(self, fs: float, f_rot: float, orders, length: int, channels: int = 1):
        from fractions import Fraction

        orders = [float(o) for o in orders]
        if not orders or min(orders) <= 0:
            raise ValueError(f'orders={orders!r} must be positive')
        if not f_rot > 0:
            raise ValueError(f'rotation frequency {f_rot!r} Hz must be positive')
        fr = [Fraction(o).limit_denominator(16) for o in orders]
        den = max(f.denominator for f in fr)
        n_per = fs * den / f_rot                     # samples per common period
        periods = int(length // n_per)
        if periods < 1:
            raise ValueError(f'signal of {length / fs:g} s is shorter than one period of '
                             f'{f_rot / den:g} Hz')
        n = min(int(round(periods * n_per)), int(length))
        self.fs = fs
        self.orders = orders
        self.first = int(length) - n               # index of the first sample used
        self._w0 = 2 * math.pi * f_rot / den       # base angular frequency
        self._mult = [int(f * den) for f in fr]    # each order's multiple of it
        m = 1 + 2 * len(orders)
        self._G = np.zeros((m, m))
        self._b = np.zeros((m, channels))
        self._pos = 0                              # index of the next sample fed
        self._rotations = np.exp(1j * (self._w0 / fs) * np.arange(min(self.CHUNK, n)))

    def add(self, x: np.ndarray) -> None:
        """The next ``len(x)`` samples ((N,) or (N, channels))."""
        x = np.asarray(x, dtype=float)
        x = x.reshape(x.shape[0], -1)
        a0 = self._pos
        self._pos += x.shape[0]
        skip = max(0, self.first - a0)
        m = self._G.shape[0]
        top = max(self._mult)
        for a in range(skip, x.shape[0], self.CHUNK):
            seg = x[a:a + self.CHUNK]
            k = seg.shape[0]
            # base phasor: exact at the piece's start, exact unit rotations within it
            z1 = np.exp(1j * (self._w0 * (a0 + a) / self.fs)) * self._rotations[:k]
            A = np.empty((k, m), order='F')
            A[:, 0] = 1.0
            z = z1
            for p in range(1, top + 1):
                for i, mult in enumerate(self._mult):
                    if mult == p:
                        A[:, 1 + 2 * i] = z.real
                        A[:, 2 + 2 * i] = z.imag
                if p < top:
                    z = z * z1
            self._G += A.T @ A
            self._b += A.T @ seg

    def result(self, channel: int = 0) -> dict:
        """{order: (amplitude, phase)} of one channel."""
        coef = np.linalg.solve(self._G, self._b[:, channel])
        return {o: (math.hypot(coef[1 + 2 * i], coef[2 + 2 * i]),
                    math.atan2(-coef[2 + 2 * i], coef[1 + 2 * i]))
                for i, o in enumerate(self.orders)}


def harmonic_fit(x: np.ndarray, fs: float, f_rot: float, orders) -> dict:
    """{order: (amplitude, phase)} of the order x f_rot components, read off exactly.

    The signal's tail is cut to a whole number of the slowest component's periods and all
    orders are fitted jointly by least squares (mean, cos, sin per order): no FFT bin, no
    leakage, exact for a signal made of those components whatever the sampling. Normal
    equations accumulated over chunks (:class:`HarmonicFit`): exact least squares, memory
    O(chunk), far faster than a QR of the whole design matrix for long records.
    """
    x = np.asarray(x, dtype=float)
    fit = HarmonicFit(fs, f_rot, orders, x.size)
    fit.add(x)
    return fit.result()


class OrbitExtent:
    """:func:`orbit_summary` of a signal fed in pieces: extrema and means, O(1) memory."""

    def __init__(self):
        self.lo = np.full(2, np.inf)
        self.hi = np.full(2, -np.inf)
        self.abs_max = np.zeros(2)
        self.sum = np.zeros(2)
        self.n = 0

    def add(self, xy: np.ndarray) -> None:
        """Samples (N, 2) of x and y."""
        if xy.shape[0] == 0:
            return
        rows = np.ascontiguousarray(xy.T)           # (2, N): reductions along rows are fast
        lo, hi = rows.min(axis=1), rows.max(axis=1)
        self.lo = np.minimum(self.lo, lo)
        self.hi = np.maximum(self.hi, hi)
        self.abs_max = np.maximum(self.abs_max, np.maximum(-lo, hi))
        self.sum += rows.sum(axis=1)
        self.n += rows.shape[1]

    def summary(self) -> dict:
        out = {}
        for j, name in enumerate('xy'):
            out[f'p2p_{name}'] = float(self.hi[j] - self.lo[j])
            out[f'amplitude_{name}'] = 0.5 * out[f'p2p_{name}']
            out[f'max_abs_{name}'] = float(self.abs_max[j])
            out[f'min_{name}'] = float(self.lo[j])
            out[f'max_{name}'] = float(self.hi[j])
            out[f'mean_{name}'] = float(self.sum[j] / self.n)
        out['range'] = max(out['p2p_x'], out['p2p_y'])
        return out


def harmonics(x, fs, f_rot, orders=(0.5, 1.0, 2.0, 3.0)) -> dict:
    """{order: amplitude} at rotation-frequency multiples (and sub-harmonics)."""
    return {o: a for o, (a, _) in harmonic_fit(x, fs, f_rot, orders).items()}


# --- orbits -----------------------------------------------------------------------------------
def orbit_summary(x: np.ndarray, y: np.ndarray) -> dict:
    """Peak-to-peak and maximum amplitude per direction of an axis orbit (SI).

    'max_abs' is the largest |displacement| from the bore centre (the origin), the paper's
    "maximum amplitude" that includes the gravity sag in y; 'amplitude' is half the
    peak-to-peak; 'range' the larger peak-to-peak of the two (the orbit's extent).
    """
    acc = OrbitExtent()
    acc.add(np.column_stack([np.asarray(x, dtype=float), np.asarray(y, dtype=float)]))
    return acc.summary()


# --- Poincare sections and motion classes -----------------------------------------------------
@dataclass(frozen=True)
class Motion:
    """Motion class of a Poincare section."""

    kind: str                 # 'period-1', 'period-2', ..., 'quasi-periodic/chaotic'
    period: int | None        # n for period-n, None otherwise
    unsure: bool              # the section still drifts or only part of it repeats
    spread: float             # extent of the section points (m)
    mismatch: float           # max |P_(k+n) - P_k| relative to the orbit size for the chosen n

    @property
    def label(self) -> str:
        return self.kind + (' (unsure)' if self.unsure else '')


MAX_PERIOD = 8


def classify(points: np.ndarray, orbit_size: float, tol: float = 2e-3,
             abs_tol: float = 1e-10) -> Motion:
    """Classify once-per-revolution points (K, >= 2 coords, m) by their smallest repeat n.

    Period n when every point comes back within ``tol`` of the orbit size (or ``abs_tol``) after
    n revolutions; otherwise quasi-periodic/chaotic. 'unsure' when the first and second halves
    of the section disagree (a long transient, notes point 10) or the repeat is marginal.
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[0] < 2 * MAX_PERIOD + 2:
        raise ValueError(f'classify needs at least {2 * MAX_PERIOD + 2} section points, got '
                         f'{0 if pts.ndim != 2 else pts.shape[0]}')
    scale = max(orbit_size, abs_tol / tol)
    spread = float(np.max(np.ptp(pts, axis=0)))

    def repeat(seg, n):
        return float(np.max(np.linalg.norm(seg[n:] - seg[:-n], axis=1))) / scale

    half = pts.shape[0] // 2
    best_n, best = None, math.inf
    for n in range(1, MAX_PERIOD + 1):
        m = repeat(pts, n)
        if m < tol:
            best_n, best = n, m
            break
        best = min(best, m)
    if best_n is not None:
        late = repeat(pts[half:], best_n)
        unsure = best > 0.5 * tol and late > 0.25 * tol
        return Motion(f'period-{best_n}', best_n, bool(unsure), spread, best)
    # no repeat over the whole section: does the second half repeat (still settling)?
    late_n = next((n for n in range(1, MAX_PERIOD + 1) if repeat(pts[half:], n) < tol), None)
    return Motion('quasi-periodic/chaotic', None, late_n is not None, spread, best)


# --- building systems over a sweep, and running them ------------------------------------------
def systems_for(model: SpindleModel, ops, tables: bool = True, rotor=None) -> list:
    """Systems of ``rotor`` (default: the lumped model) for many operating points."""
    return _rotor(rotor).build_many(model, ops, tables)


def starts_for(systems, start: str, rotor=None) -> list:
    """Initial states for each system: static equilibrium or bore centre."""
    if start not in dyn.START_MODES:
        raise ValueError(f'start={start!r}: allowed {", ".join(dyn.START_MODES)}')
    r = _rotor(rotor)
    return [r.start_state(s, start) for s in systems]


def _rotor(rotor):
    from .rotor import rotor_model
    return rotor if rotor is not None else rotor_model()       # (SWEEP_ROTOR: lumped)


def _probe_column(dof_names: tuple, probe_index: int, dof: str) -> int:
    """Column of ``dof``: 'x' / 'y' are the probe's, any other a coordinate's name."""
    if dof in ('x', 'y'):
        return probe_index + (dof == 'y')
    if dof not in dof_names:
        raise ValueError(f'dof={dof!r}: allowed x, y (the probe) or {", ".join(dof_names)}')
    return dof_names.index(dof)


@dataclass(frozen=True)
class SweepResult:
    """Per case: Poincare points, extrema and motion class, after the transient (SI)."""

    ops: tuple                # OperatingPoint per case
    sections: np.ndarray      # (S, K, n_state)
    extrema: np.ndarray       # (S, 2, n_dof) min / max of each position
    motions: tuple            # Motion per case (None where the run failed)
    status: np.ndarray        # (S,) 0 ok, else dynamics.STATUS_*
    start: str
    n_rev: int
    n_skip: int
    dof_names: tuple = dyn.DOF_NAMES
    rotor_model: str = 'lumped'
    probe_station: str = 'rotor_centre'
    probe_index: int = 0      # coordinate of the probe's x (its y is the next)
    means: np.ndarray | None = None   # (S, n_dof) mean of each position over the same samples

    def max_amplitude(self, dof: str = 'y') -> np.ndarray:
        """Largest |displacement| from the bore centre per case (the paper's Figs. 17-19);
        ``dof`` 'x' / 'y' at the probe, or a coordinate's name."""
        j = _probe_column(self.dof_names, self.probe_index, dof)
        return np.max(np.abs(self.extrema[:, :, j]), axis=1)

    def peak_to_peak(self, dof: str = 'y') -> np.ndarray:
        j = _probe_column(self.dof_names, self.probe_index, dof)
        return self.extrema[:, 1, j] - self.extrema[:, 0, j]

    def zero_peak(self, dof: str = 'y') -> np.ndarray:
        """0-peak about the mean per case, max(max - mean, mean - min), as a vibrometer (which
        has no absolute zero) reads it; ``dof`` as :meth:`max_amplitude`."""
        if self.means is None:
            raise ValueError('this sweep result carries no means (made without them): no '
                             '0-peak amplitude')
        j = _probe_column(self.dof_names, self.probe_index, dof)
        mean = self.means[:, j]
        return np.maximum(self.extrema[:, 1, j] - mean, mean - self.extrema[:, 0, j])


def sweep(model: SpindleModel, ops, n_rev: int = 300, n_skip: int = 200,
          start: str = 'equilibrium', dt: float = 1e-5, threads=None, chunk: int = 0,
          progress=None, rotor=None, station=None) -> SweepResult:
    """Run every operating point to ``n_rev`` revolutions in parallel; classify each.

    ``chunk`` > 0 runs in batches of that many cases and calls ``progress(n_done)`` after each
    (for progress bars); 0 runs all at once. ``rotor``: a :class:`~.rotor.RotorModel`
    (default: the lumped model); ``station``: where the motion is classified (default: the
    model's probe station).
    """
    rotor = _rotor(rotor)
    station = rotor.station(station)
    ops = tuple(ops)
    if not ops:
        raise ValueError('sweep needs at least one operating point')
    if n_rev - n_skip < 2 * MAX_PERIOD + 2:
        raise ValueError(f'revs={n_rev} with transient_revs={n_skip} leaves {n_rev - n_skip} '
                         f'section points: allowed revs - transient_revs >= '
                         f'{2 * MAX_PERIOD + 2}')
    systems = rotor.build_many(model, ops, tables=False)     # the worker threads fill them
    speeds = [o.speed for o in ops]
    for i in {int(np.argmin(speeds)), int(np.argmax(speeds))}:   # damping / modes extremes
        rotor.check_step(systems[i], rotor.equilibrium(systems[i]), dt)
    starts = starts_for(systems, start, rotor)
    chunk = chunk or len(ops)
    parts = []
    for a in range(0, len(ops), chunk):
        parts.append(rotor.run_cases(systems[a:a + chunk], starts[a:a + chunk], n_rev, n_skip,
                                     dt, threads))
        if progress:
            progress(min(a + chunk, len(ops)))
    sections = np.concatenate([p[0] for p in parts])
    extrema = np.concatenate([p[1] for p in parts])
    means = extrema[:, 2] if extrema.shape[1] > 2 else None      # (min, max, mean rows)
    extrema = extrema[:, :2]
    status = np.concatenate([p[2] for p in parts])
    motions = []
    for i in range(len(ops)):
        if status[i] != dyn.STATUS_OK:
            motions.append(None)
            continue
        pos = rotor.probe(sections[i], station)
        size = rotor.orbit_size(extrema[i], station)
        motions.append(classify(np.column_stack([pos, rotor.probe_velocity(
            sections[i], station) / ops[i].speed]), size))
    return SweepResult(ops, sections, extrema, tuple(motions), status, start, n_rev, n_skip,
                       rotor.dof_names, rotor.name, station, rotor.probe_index(station),
                       means)


def bifurcation(model: SpindleModel, op: OperatingPoint, speeds_rpm, **kw) -> SweepResult:
    """Poincare points against speed at the fits of ``op`` (paper Figs. 9 and 11)."""
    ops = [replace(op, speed=float(n) * RPM) for n in speeds_rpm]
    return sweep(model, ops, **kw)


def poincare(model: SpindleModel, op: OperatingPoint, n_rev: int = 300, n_skip: int = 200,
             start: str = 'equilibrium', dt: float = 1e-5, rotor=None,
             station=None) -> SweepResult:
    """One operating point's Poincare section (paper Fig. 10)."""
    return sweep(model, [op], n_rev=n_rev, n_skip=n_skip, start=start, dt=dt, threads=1,
                 rotor=rotor, station=station)


# --- one operating point, steady state --------------------------------------------------------
@dataclass(frozen=True)
class SteadyRun:
    """A trajectory at one operating point and its analysis after the transient (SI)."""

    op: OperatingPoint
    trajectory: dyn.Trajectory
    transient: float                  # s discarded before the analysis
    summary: dict                     # orbit, harmonics, natural frequencies (SI)
    rotor_model: str = 'lumped'
    probe_station: str = 'rotor_centre'
    probe_index: int = 0              # coordinate of the probe's x (its y is the next)

    @property
    def steady(self) -> slice:
        return slice(int(round(self.transient * self.trajectory.sample_rate)), None)

    def signal(self, dof: str = 'y') -> np.ndarray:
        """After the transient: 'x' / 'y' at the probe, or a coordinate by its name."""
        j = _probe_column(self.trajectory.dof_names, self.probe_index, dof)
        return self.trajectory.states[self.steady, j]


def steady_run(model: SpindleModel, op: OperatingPoint, duration: float = 1.0,
               transient: float = 0.2, dt: float = 1e-5, start: str = 'equilibrium',
               orders=(0.5, 1.0, 2.0, 3.0), rotor=None, station=None) -> SteadyRun:
    """Simulate ``duration`` s on ``rotor`` (default: the lumped model), analyse what follows
    the first ``transient`` s at ``station`` (default: the model's probe station).

    A core-level reference; the commands run points through the engine
    (:mod:`spindle_sim.engine.point`, :func:`spindle_sim.engine.headless.steady`). Kept for
    the core's tests, which check the engine's runs against it (``test_engine``,
    ``test_analysis``, ``test_design``)."""
    if not 0 <= transient < duration:
        raise ValueError(f'transient_s={transient!r} must be in 0 to duration_s={duration!r}')
    if op.speed <= 0:
        raise ValueError('speed_rpm must be > 0 to analyse a rotating spindle')
    rotor = _rotor(rotor)
    station = rotor.station(station)
    system = rotor.build(model, op)
    tr = rotor.simulate(system, duration, dt, start)
    rest = np.concatenate([tr.y_eq, np.zeros(rotor.n_dof)])    # (the run's own equilibrium)
    run = SteadyRun(op, tr, transient, {}, rotor.name, station, rotor.probe_index(station))
    x, y = run.signal('x'), run.signal('y')
    f_rot = op.speed / (2 * math.pi)
    summary = run.summary
    summary.update(orbit_summary(x, y))
    fs = tr.sample_rate
    summary['harmonics_x'] = harmonics(x, fs, f_rot, orders)
    summary['harmonics_y'] = harmonics(y, fs, f_rot, orders)
    summary['rotation_frequency'] = f_rot
    summary['natural_frequencies'] = [float(v) for v in
                                      rotor.natural_frequencies(system, rest)]
    summary['equilibrium'] = [float(v) for v in tr.y_eq]
    summary['dof_names'] = tuple(rotor.dof_names)
    summary['probe_station'] = station
    summary['support'] = [{'side': s.side, 'bearing': s.bearing, 'K_r': s.K_r, 'K_b': s.K_b,
                           'C_r': s.C_r, 'C_b': s.C_b, 'clearance': s.clearance}
                          for s in system.supports]
    return run
