"""``spindle-sim calibrate``: fit what cannot be measured to measured vibrometer features, then
predict the measurements that were not used.

Targets are *features*: per record (one speed) and direction, the 1X amplitude and phase, the 2X
amplitude, the 0-peak amplitude about the mean, the maximum amplitude (half the fluctuation
range) and the peak-to-peak range, all computed by :func:`spindle_sim.core.signals.signal_summary`
(``analyze``'s function: median-averaging filter, exact harmonic fit) on the measured record and
on the simulated one alike, over the same window after the transient. A table of measured values
per speed can stand in for records. Critical speeds are features too (:class:`CriticalTarget`): a
published range of speeds, or a peak located in a measured amplitude-vs-speed table, against the
model's Campbell crossings (1X, or 2X by name).

A record whose motion is not period-1 (its once-per-revolution section points scatter) gives
features that jump with the parameters: it is left out of the fit with a note.

The simulated record is the node's vibrometer signal without its random noise: the model
(``rotor`` at ``station``) integrated from the static equilibrium at the record's speed and fits,
through :class:`.core.vibrometer.Vibrometer` (runout and speckle phase-locked to the shaft angle,
low-pass, quantization). Parameters are fitted by ``scipy.optimize.least_squares`` (trust region,
bounds from the validators, for the fits from the model file's tolerance classes) on residuals
scaled by an error model (1 % of the measured value plus a floor), started from the best point of a
global stage (a Latin hypercube over the bounds, its points run in parallel); confidence
intervals and correlations follow from the Jacobian at the optimum, and a parameter the data
cannot determine (a near-null direction of the scaled Jacobian, or fewer features than
parameters) is reported as not identifiable, with no interval. A goodness-of-fit check (reduced
chi-square against the error model, the largest residual in sigma, every critical range met)
decides whether the model fits at all: when it does not, no interval is given
(``verdict`` ``'does not fit'``); a measured value that no parameter inside the bounds reaches
is named with the range the model reaches (``'unreachable'``).

Compute only (no plots, no files): :mod:`.cli` draws and writes.
"""

from __future__ import annotations

import math
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace

import numpy as np

from ...core.signals import signal_summary
from ...core.params import GMM, INPUT_RANGES, RPM, UM, OperatingPoint, SpindleModel, check_range
from ...core.vibrometer import Vibrometer
from ...engine.settings import SPEC as _SPEC
from ...engine.point import run_point

FEATURES = ('amplitude_1x', 'phase_1x', 'amplitude_2x', 'zero_peak', 'max_amplitude', 'p2p')
PHASE_SIGMA_DEG = 1.0          # error model: a phase residual of 1 deg weighs as 1 sigma
REL_SIGMA = 0.01               # amplitudes: 1 % of the measured value ...
FLOOR_SIGMA = 0.01 * UM        # ... plus 10 nm for harmonics (a fit over many revolutions)
EXTREME_FLOOR_SIGMA = 0.1 * UM  # ... plus 100 nm for max amplitude and p-p: extremes of a
#                                 signal carry its noise (the node's vibrometer: 14 nm rms)
IDENTIFIABLE_RATIO = 1e-3      # smallest / largest singular value of the normalised Jacobian
EXTREMES = ('zero_peak', 'max_amplitude', 'p2p')
PERIODIC_SCATTER = 0.03        # section points within 3 % of the orbit's p-p (or ...)
PERIODIC_FLOOR = 0.05 * UM     # ... 50 nm: the noise) of those a period earlier: period-1


@dataclass(frozen=True)
class Param:
    """A fittable parameter at the edge (its unit in its name) and its bounds; :func:`apply`
    says what it changes."""

    name: str
    low: float
    high: float
    log: bool = False              # the global stage samples it evenly in its logarithm

    def check(self, value: float) -> float:
        return check_range(self.name, value, self.low, self.high, '')


PARAMS = {p.name: p for p in (
    Param('unbalance_gmm', *INPUT_RANGES['unbalance_gmm'][:2], log=True),
    Param('unbalance_phase_deg', -360.0, 360.0),       # ahead of the shaft's reference
    Param('damping_loss_factor', 1e-4, 0.5, log=True),  # eta: C_r = eta K_r / w
    Param('pedestal_damping', 0.0, 100.0),             # beta_b, us: C_b = beta_b K_b
    # the node's ranges, from its one validator's table
    Param('temperature_scale', _SPEC['temperature_scale'].low, _SPEC['temperature_scale'].high),
    Param('runout_um', _SPEC['vibrometer.runout_um'].low, _SPEC['vibrometer.runout_um'].high),
    # the fits: radial C_0 and diametral Delta I, bounded by the validator and, when the model
    # file carries them, by its tolerance classes (:func:`bounds_for`)
    Param('clearance_um', *INPUT_RANGES['clearance_um'][:2]),
    Param('interference_um', *INPUT_RANGES['interference_um'][:2]),
)}
FIT_PARAMS = ('clearance_um', 'interference_um')     # parameters of the operating point


def bounds_for(model: SpindleModel, name: str, speeds_rpm=()) -> tuple:
    """(low, high, why) of a fitted parameter: the validator's range, narrowed for the fits by
    the model file's tolerance classes (ISO 286, per bearing: their hull, as the model has one
    C_0 and one Delta I for both positions) and, for the clearance, by the thermal change the
    model applies at ``speeds_rpm`` (C_0 + change must stay >= 0)."""
    p = PARAMS[name]
    lo, hi, why = p.low, p.high, 'the validator'
    fits = getattr(model, 'fits', None)
    if name in FIT_PARAMS and fits is not None and fits.bearings:
        rng = fits.clearance_range if name == 'clearance_um' else fits.interference_range
        lo, hi = max(lo, rng[0] / UM), min(hi, rng[1] / UM)
        seat = 'bore' if name == 'clearance_um' else 'shaft'
        why = 'ISO 286 classes ' + ', '.join(f'{getattr(b, seat).fit} ({b.bearing})'
                                              for b in fits.bearings)
    if name == 'clearance_um' and len(speeds_rpm):
        from ...core.clearance import thermal_clearance_change
        close = max(-thermal_clearance_change(model, side, n * RPM) / UM
                    for side in ('left', 'right') for n in speeds_rpm)
        if close > lo:
            lo, why = close, why + f'; the thermal change closes {close:.3g} um at speed'
    return lo, hi, why


def nominal_fits(model: SpindleModel) -> dict:
    """{'clearance_um', 'interference_um'}: the model file's nominal fits (None: not given)."""
    f = getattr(model, 'fits', None)
    return {'clearance_um': None if f is None or f.clearance is None else f.clearance / UM,
            'interference_um': None if f is None or f.interference is None
            else f.interference / UM}


def current(model: SpindleModel, vib, temperature_scale: float = 1.0) -> dict:
    """The model's (and the vibrometer's) value of every parameter, at the edge;
    ``temperature_scale`` is the node's parameter: the factor :func:`apply` puts on the model's
    temperature rises (those of its file), which the model does not carry."""
    return {'unbalance_gmm': model.unbalance / GMM,
            'unbalance_phase_deg': math.degrees(model.unbalance_phase),
            'damping_loss_factor': model.inner_loss_factor,
            'pedestal_damping': model.outer_beta * 1e6,
            'temperature_scale': float(temperature_scale), 'runout_um': vib.runout / UM}


def apply(model: SpindleModel, vib, values: dict):
    """(model, vibrometer config) with ``values`` (edge units; any subset of :data:`PARAMS`);
    ``temperature_scale`` scales the model's temperature rises as the node's parameter does."""
    ch = {}
    if 'unbalance_gmm' in values:
        ch['unbalance'] = values['unbalance_gmm'] * GMM
    if 'unbalance_phase_deg' in values:
        ch['unbalance_phase'] = math.radians(values['unbalance_phase_deg'])
    if 'damping_loss_factor' in values:
        ch['inner_loss_factor'] = values['damping_loss_factor']
    if 'pedestal_damping' in values:
        ch['outer_beta'] = values['pedestal_damping'] * 1e-6
    if 'temperature_scale' in values:
        s, t = values['temperature_scale'], model.temperatures
        ch['temperatures'] = replace(t, pedestal=t.pedestal * s, outer_ring=t.outer_ring * s,
                                     inner_ring=t.inner_ring * s, ball=t.ball * s,
                                     shaft=t.shaft * s)
    if 'runout_um' in values:
        vib = replace(vib, runout=values['runout_um'] * UM)
    return (replace(model, **ch) if ch else model), vib


# --- targets ------------------------------------------------------------------------------------
@dataclass
class Target:
    """One measured operating point: its fits and speed, the analysed window and the features.

    ``features``: {(feature, axis): value (SI; phase in deg)}, axis 'x', 'y' or 'max' (the
    larger of the two). ``window``: (t0, t1) s of simulated time, absolute when the record is
    angle-referenced (ours: t = 0 at shaft angle 0), else None (the simulation then analyses
    ``duration`` s after ``transient`` s). ``series``: (t, x, y) of a record, for the plots.
    """

    label: str
    op: OperatingPoint
    features: dict
    sample_rate: float = 100e3
    window: tuple | None = None
    duration: float = 0.2
    filter_window: int = 5
    series: tuple | None = None
    referenced: bool = False
    holdout: bool = False
    motion: str | None = None       # 'period-1', 'period-k', 'non-periodic' (None: not known)

    @property
    def speed_rpm(self) -> float:
        return round(self.op.speed / RPM, 6)


def features_of(summary: dict, wanted=FEATURES) -> dict:
    """{(feature, axis): value} of a :func:`signal_summary` (SI; phase in deg)."""
    out = {}
    for axis in ('x', 'y'):
        a = summary.get(axis)
        if a is None:
            continue
        vals = {'amplitude_1x': a['harmonics'][1.0], 'amplitude_2x': a['harmonics'][2.0],
                'phase_1x': math.degrees(a['phases'][1.0]), 'max_amplitude': a['amplitude'],
                'zero_peak': a['zero_peak'], 'p2p': a['range']}
        out.update({(k, axis): float(vals[k]) for k in wanted})
    for k in wanted:
        if k != 'phase_1x' and (k, 'x') in out and (k, 'y') in out:
            out[(k, 'max')] = max(out[(k, 'x')], out[(k, 'y')])
    return out


def record_target(label: str, series, op: OperatingPoint, referenced: bool, t_start: float,
                  duration: float | None, filter_window: int, wanted) -> Target:
    """A target from a loaded record (``io.csv_import.MeasuredSeries``): its features over the
    window from ``t_start`` s after its first sample for ``duration`` s (default: to the end)."""
    t = series.time
    t0 = t[0] + t_start
    t1 = t0 + duration if duration else t[-1]
    keep = (t >= t0 - 1e-12) & (t <= t1 + 1e-12)
    if keep.sum() < 64:
        raise ValueError(f'{label}: only {int(keep.sum())} samples from {t0:g} to {t1:g} s '
                         f'(--t-start-s {t_start:g}): the record is too short for its window')
    x, y = series.x[keep], None if series.y is None else series.y[keep]
    s = signal_summary(x, y, series.sample_rate, op.speed / (2 * math.pi), filter_window)
    # per direction only: 'max' would count one of them twice
    feats = {k: v for k, v in features_of(s, wanted).items() if k[1] in ('x', 'y')}
    tt = t[keep]
    return Target(label, op, feats, float(series.sample_rate),
                  (float(tt[0]), float(tt[-1])) if referenced else None,
                  float(tt[-1] - tt[0]), filter_window, (tt, x, y), referenced,
                  motion=motion_class(x, y, series.sample_rate, op.speed / (2 * math.pi),
                                      filter_window))


def motion_class(x, y, fs: float, f_rot: float, filter_window: int = 5,
                 max_period: int = 4) -> str | None:
    """'period-k' (k <= ``max_period``) or 'non-periodic' from the once-per-revolution section
    of the (median-filtered) record: the smallest k whose points repeat within
    :data:`PERIODIC_SCATTER` of the orbit's p-p (or :data:`PERIODIC_FLOOR`); None when the
    record has fewer than 3 max_period revolutions."""
    from ...core.signals import median_average_filter
    n = len(x)
    revs = int((n - 1) / fs * f_rot)
    if revs < 3 * max_period:
        return None
    t = np.arange(n) / fs
    tk = np.arange(revs + 1) / f_rot
    chans = [median_average_filter(np.asarray(c, float), filter_window)
             for c in (x, y) if c is not None]
    pts = np.stack([np.interp(tk, t, c) for c in chans], axis=1)
    size = max(float(np.ptp(c)) for c in chans)
    tol = max(PERIODIC_SCATTER * size, PERIODIC_FLOOR)
    for k in range(1, max_period + 1):
        d = np.sqrt(np.mean(np.sum((pts[k:] - pts[:-k]) ** 2, axis=1)))
        if d <= tol:
            return f'period-{k}'
    return 'non-periodic'


TABLE_COLUMNS = {'amplitude_1x_um': 'amplitude_1x', 'phase_1x_deg': 'phase_1x',
                 'amplitude_2x_um': 'amplitude_2x', 'zero_peak_um': 'zero_peak',
                 'max_amplitude_um': 'max_amplitude', 'p2p_um': 'p2p'}


def table_targets(path: str, op_for, filter_window: int) -> list:
    """Targets from a CSV of measured values per speed: ``speed_rpm`` and any of
    :data:`TABLE_COLUMNS`, with ``_x`` / ``_y`` for one direction, none for the larger."""
    import csv
    with open(path, newline='', encoding='utf-8') as f:
        rows = list(csv.reader(f))
    if not rows or 'speed_rpm' not in [c.strip() for c in rows[0]]:
        raise ValueError(f'{path}: a table needs a speed_rpm column')
    head = [c.strip() for c in rows[0]]
    cols = {}
    for j, name in enumerate(head):
        base, axis = name, 'max'
        for suffix in ('_x', '_y'):
            stem = name[:-2]
            if name.endswith(suffix) and stem in TABLE_COLUMNS:
                base, axis = stem, suffix[1]
        if base in TABLE_COLUMNS:
            cols[j] = (TABLE_COLUMNS[base], axis, base.endswith('_deg'))
        elif name != 'speed_rpm':
            raise ValueError(f'{path}: unknown column {name!r}; allowed speed_rpm, '
                             + ', '.join(f'{c}[_x|_y]' for c in TABLE_COLUMNS))
    if not cols:
        raise ValueError(f'{path}: no feature column (allowed: {", ".join(TABLE_COLUMNS)})')
    js = head.index('speed_rpm')
    out = []
    for k, r in enumerate(rows[1:], start=2):
        if not any(c.strip() for c in r):
            continue
        try:
            n = float(r[js])
            feats = {}
            for j, (feat, axis, deg) in cols.items():
                if j < len(r) and r[j].strip():
                    feats[(feat, axis)] = float(r[j]) * (1.0 if deg else UM)
        except (ValueError, IndexError):
            raise ValueError(f'{path}, line {k}: not a number in {r!r}') from None
        if feats.get(('phase_1x', 'max')) is not None:
            raise ValueError(f'{path}: phase_1x_deg needs a direction (_x or _y)')
        out.append(Target(f'{path}:{k}', op_for(n), feats, filter_window=filter_window))
    if not out:
        raise ValueError(f'{path}: no data rows')
    return out


# --- the model's side ---------------------------------------------------------------------------
@dataclass
class Simulator:
    """The model's features for targets: ``rotor`` at ``station``, ``vib`` (VibrometerConfig;
    its random noise is switched off), from the static equilibrium; ``transient`` s before an
    unreferenced target's window."""

    rotor: object
    station: str
    vib: object
    transient: float = 0.3
    workers: int = 1
    client: object = None          # a distributed.Client: one task per target
    evaluations: int = 0
    seconds: list = field(default_factory=list)

    def series(self, model, vib, target: Target):
        """(t, x, y) of the simulated vibrometer over the target's window: its expected value,
        without the random noise and without the 1 nm quantization (a step function of the
        parameters, which would make every finite-difference derivative noise)."""
        return _simulate(self.rotor, self.station, model,
                         replace(vib, enable_noise=False, enable_quantization=False), target,
                         self.transient)

    def features(self, model, vib, targets) -> list:
        import time
        t = time.perf_counter()
        if self.client is not None:               # what a worker needs, not the client
            task = replace(self, client=None, seconds=[])
            light = [replace(t, series=None) for t in targets]
            futs = self.client.map(_features_task, [task] * len(light), [model] * len(light),
                                   [vib] * len(light), light, pure=False)
            out = self.client.gather(futs)
        elif self.workers > 1 and len(targets) > 1:
            with ThreadPoolExecutor(min(self.workers, len(targets))) as ex:
                out = list(ex.map(lambda tg: _features_task(self, model, vib, tg), targets))
        else:
            out = [_features_task(self, model, vib, tg) for tg in targets]
        self.evaluations += 1
        self.seconds.append(time.perf_counter() - t)
        return out

    def features_batch(self, cases) -> list:
        """Features of several parameter points at once, every (point, target) pair one task
        (threads or Dask): ``cases`` [(model, vib, targets)]; per case a list of dicts, or the
        ValueError (a divergence, a refused value) that case raised."""
        import time
        t0 = time.perf_counter()
        tasks = [(k, m, v, tg) for k, (m, v, tgs) in enumerate(cases) for tg in tgs]

        def one(task):
            try:
                return _features_task(self, task[1], task[2], task[3])
            except ValueError as e:
                return e
        if self.client is not None and tasks:
            light = replace(self, client=None, seconds=[])
            futs = self.client.map(_features_safe, [light] * len(tasks),
                                   [t[1] for t in tasks], [t[2] for t in tasks],
                                   [replace(t[3], series=None) for t in tasks], pure=False)
            got = self.client.gather(futs)
        elif self.workers > 1 and len(tasks) > 1:
            with ThreadPoolExecutor(min(self.workers, len(tasks))) as ex:
                got = list(ex.map(one, tasks))
        else:
            got = [one(t) for t in tasks]
        out = [[] for _ in cases]
        for (k, *_), g in zip(tasks, got):
            out[k].append(g)
        self.evaluations += len(cases)
        per = (time.perf_counter() - t0) / max(len(cases), 1)
        self.seconds.extend([per] * len(cases))
        return [next((g for g in o if isinstance(g, Exception)), o) for o in out]


def _features_safe(sim, model, vib, target):
    """A worker's task: the features, or the refusal / divergence as a plain ValueError (what
    comes back must unpickle: the model's own exception classes take more arguments)."""
    try:
        return _features_task(sim, model, vib, target)
    except ValueError as e:
        return ValueError(' '.join(str(e).split()))


def _features_task(sim: Simulator, model, vib, target: Target) -> dict:
    t, x, y = sim.series(model, vib, target)
    f_rot = target.op.speed / (2 * math.pi)
    s = signal_summary(x, y, target.sample_rate, f_rot, target.filter_window)
    out = features_of(s, sorted({k for k, _ in target.features}))
    out['motion'] = motion_class(x, y, target.sample_rate, f_rot, target.filter_window)
    return out


def _simulate(rotor, station, model, vib, target: Target, transient: float):
    fs = target.sample_rate
    if target.window is not None:
        i0, i1 = int(round(target.window[0] * fs)), int(round(target.window[1] * fs))
    else:
        i0 = int(round(transient * fs)) + 1
        i1 = i0 + int(round(target.duration * fs))
    # the engine's one way to run a point: its step rule, the node's RK4 steps per sample
    states, rest = run_point(rotor, model, target.op, fs, i1)
    pos = rotor.probe(states, station) - rotor.probe(rest[None, :], station)
    t = np.arange(1, i1 + 1) / fs
    meas = Vibrometer(replace(vib, sample_rate=fs)).process(pos[:, 0], pos[:, 1],
                                                            target.op.speed * t)
    k = slice(max(i0 - 1, 0), i1)
    return t[k], meas[0, k], meas[1, k]


# --- critical speeds ----------------------------------------------------------------------------
CAMPBELL_SPEEDS_RPM = np.arange(500.0, 24000.0 + 1.0, 1000.0)  # the model's Campbell grid
#   (its crossings interpolated linearly: within 1 rpm of a 250 rpm grid's)
RANGE_MET = 0.02               # a range is met when its residual is within 2 % of its width
ORDERS = {'1X': 1.0, '2X': 2.0}


@dataclass
class CriticalTarget:
    """A critical speed: the ``index``-th crossing (1 = lowest) of the ``order`` line (1X: the
    conventional critical speed; 2X: a secondary resonance) with the model's whirl lines lies in
    [``low``, ``high``] rpm. Residual: 0 inside, the distance outside scaled by the width."""

    label: str
    order: float
    index: int
    low: float
    high: float
    source: str = 'given'
    holdout: bool = False

    @property
    def name(self) -> str:
        return f'{self.order:g}X:{self.index}'

    def residual(self, speed: float | None, top: float = CAMPBELL_SPEEDS_RPM[-1]) -> float:
        w = max(self.high - self.low, 1.0)
        if speed is None:                  # no crossing on the grid: past its top
            speed = top + w
        if speed < self.low:
            return (speed - self.low) / w
        if speed > self.high:
            return (speed - self.high) / w
        return 0.0


def parse_critical(items) -> list:
    """``[ORDER:]LO-HI`` strings (ORDER 1X, the default, or 2X) into CriticalTargets, numbered
    per order in the order of their speeds."""
    out = []
    for it in items:
        text = str(it).strip()
        order, sep, rest = text.partition(':')
        if not sep:
            order, rest = '1X', text
        lo, dash, hi = rest.partition('-')
        try:
            if order.upper() not in ORDERS or not dash:
                raise ValueError
            lo, hi = float(lo), float(hi)
        except ValueError:
            raise ValueError(f'--critical-speeds-rpm {it!r}: give [1X:|2X:]LO-HI in rpm, e.g. '
                             '6000-8000 or 2X:6000-8000') from None
        check_range('critical speed', lo, 1.0, 24000.0, 'rpm')
        check_range('critical speed', hi, lo, 24000.0, 'rpm')
        out.append([ORDERS[order.upper()], lo, hi, text])
    targets = []
    for order in sorted({o for o, *_ in out}):
        rows = sorted((r for r in out if r[0] == order), key=lambda r: r[1])
        for k, (o, lo, hi, text) in enumerate(rows, start=1):
            if k > 1 and lo < rows[k - 2][2]:
                raise ValueError(f'--critical-speeds-rpm {text!r} overlaps {rows[k - 2][3]!r}')
            targets.append(CriticalTarget(text, o, k, lo, hi))
    return targets


def table_peaks(path: str, column: str | None = None) -> list:
    """Critical speeds located in an amplitude-vs-speed table (CSV, ``speed_rpm`` and an
    amplitude column, the first one that is not ``speed_rpm`` unless ``column`` names it): each
    interior local maximum, as a 1X range of +- half the speed spacing about the vertex of the
    parabola through it and its neighbours."""
    import csv
    with open(path, newline='', encoding='utf-8') as f:
        rows = [r for r in csv.reader(f) if any(c.strip() for c in r)]
    head = [c.strip() for c in rows[0]]
    if 'speed_rpm' not in head:
        raise ValueError(f'{path}: a table needs a speed_rpm column')
    cols = [c for c in head if c != 'speed_rpm']
    col = column or (cols[0] if cols else None)
    if col not in head:
        raise ValueError(f'{path}: no amplitude column {col!r} (columns {", ".join(head)})')
    js, ja = head.index('speed_rpm'), head.index(col)
    try:
        pts = sorted((float(r[js]), float(r[ja])) for r in rows[1:])
    except (ValueError, IndexError):
        raise ValueError(f'{path}: a row is not numbers') from None
    n = np.array([p[0] for p in pts])
    a = np.array([p[1] for p in pts])
    out = []
    for i in range(1, len(n) - 1):
        if a[i] > a[i - 1] and a[i] >= a[i + 1]:
            x = n[i - 1:i + 2]
            c = np.polyfit(x - n[i], a[i - 1:i + 2], 2)
            v = n[i] - c[1] / (2 * c[0]) if c[0] < 0 else n[i]
            h = 0.5 * max(n[i + 1] - n[i], n[i] - n[i - 1])
            out.append(CriticalTarget(f'{path}: peak of {col} near {v:.0f} rpm', 1.0,
                                      len(out) + 1, v - h, v + h, source=path))
    if not out:
        raise ValueError(f'{path}: no peak in {col} (a local maximum inside the speed range)')
    return out


def crossings(rotor, model, clearance_um: float, interference_um: float,
              speeds_rpm=CAMPBELL_SPEEDS_RPM) -> dict:
    """{order: [speed_rpm, ...]}: the model's Campbell crossings of the 1X and 2X lines, lowest
    first (crossings of one order closer than 1 % in speed, the forward and backward halves of a
    nearly straight-line mode, merged)."""
    from ...core.flexible.campbell import campbell
    res = campbell(rotor, model, speeds_rpm, clearance_um, interference_um, n_modes=4)
    out = {}
    for order in ORDERS.values():
        ss = sorted(c['speed_rpm'] for c in res['critical'] if c['order'] == order)
        merged = []
        for s_ in ss:
            if merged and s_ - merged[-1] < 0.01 * s_:
                continue
            merged.append(s_)
        out[order] = merged
    return out


def campbell_grid(critical) -> np.ndarray:
    """The Campbell grid a fit to ``critical`` needs: to 1.5 times its highest range (a
    crossing's index counts from below), at most the validator's 24000 rpm."""
    top = max([c.high for c in critical] + [2000.0])
    return CAMPBELL_SPEEDS_RPM[CAMPBELL_SPEEDS_RPM <= min(1.5 * top + 1000.0, 24000.0)]


def crossing_for(target: CriticalTarget, cross: dict) -> float | None:
    ss = cross.get(target.order, [])
    return ss[target.index - 1] if len(ss) >= target.index else None


# --- the fit ------------------------------------------------------------------------------------
MAX_SIGMA = 4.0                # a record feature more than 4 sigma off: the model does not fit
CHI2_QUANTILE = 0.999          # reduced chi-square above this quantile: the model does not fit
EXIT_DOES_NOT_FIT = 3          # the command's exit status when the verdict is not a fit
LOCAL_STARTS = 2               # local least squares from this many of the best global points
#                                (and from the start point, when it is not one of them)


def _wrap_deg(d):
    return (np.asarray(d) + 180.0) % 360.0 - 180.0


def _sigma(key, meas) -> float:
    if key[0] == 'phase_1x':
        return PHASE_SIGMA_DEG
    floor = EXTREME_FLOOR_SIGMA if key[0] in EXTREMES else FLOOR_SIGMA
    return REL_SIGMA * abs(meas) + floor


def residuals(targets, predicted) -> np.ndarray:
    """Scaled residuals, feature by feature (the order of :func:`residual_keys`)."""
    out = []
    for tg, pr in zip(targets, predicted):
        for key, meas in sorted(tg.features.items()):
            sim = pr[key]
            d = float(_wrap_deg(sim - meas)) if key[0] == 'phase_1x' else sim - meas
            out.append(d / _sigma(key, meas))
    return np.asarray(out)


def residual_keys(targets) -> list:
    return [(tg.label, tg.speed_rpm, k) for tg in targets for k in sorted(tg.features)]


class CalibrationError(ValueError):
    """A calibration that cannot be done or did not converge (one line, names the cause)."""


class _Spent(Exception):
    """The fit's model runs are used up."""


def _retarget(targets, values):
    """The targets at the fitted fits (the operating point's clearance / interference)."""
    ch = {}
    if 'clearance_um' in values:
        ch['clearance'] = values['clearance_um'] * UM
    if 'interference_um' in values:
        ch['interference'] = values['interference_um'] * UM
    return [replace(t, op=replace(t.op, **ch)) for t in targets] if ch else list(targets)


def _check_bounds(fit, bounds, model, speeds):
    lo, hi, why = [], [], []
    for n in fit:
        a, b, w = bounds_for(model, n, speeds)
        if bounds and n in bounds:
            u, v = bounds[n]
            if not (a - 1e-12 <= u < v <= b + 1e-12):
                raise CalibrationError(f'--bounds {n}={u:g}:{v:g}: allowed within {a:g} to '
                                       f'{b:g} ({w}), low below high')
            a, b, w = u, v, f'--bounds (within {w})'
        lo.append(a)
        hi.append(b)
        why.append(w)
    return np.array(lo, float), np.array(hi, float), why


def calibrate(model, vib, targets, fit, initial=None, sim: Simulator = None, progress=None,
              max_evaluations: int = 200, temperature_scale: float = 1.0, critical=(),
              bounds=None, global_samples: int | None = None, fits_at=None, rotor=None,
              seed: int = 0) -> dict:
    """Fit the parameters named in ``fit`` to the non-holdout ``targets`` and ``critical``
    speeds; predict the holdouts.

    ``model`` has the temperature rises of its file; ``temperature_scale`` (the node's
    parameter, e.g. of the records' params file) scales them, as :func:`apply` does: the fit
    starts from ``apply(model, vib, current(model, vib, temperature_scale))``; a fitted clearance
    or interference from ``initial``, else the model file's nominal fit, else the middle of its
    bounds (never from a record). ``bounds``: {name: (low, high)} narrowing :func:`bounds_for`.
    ``fits_at``: {'clearance_um', 'interference_um'} where the Campbell diagram of ``critical``
    is taken when they are not fitted. ``rotor``: the rotor model of the Campbell diagram
    (default ``sim.rotor``).

    The global stage: ``global_samples`` points of a Latin hypercube over the bounds (default
    4 + 4 per parameter; for one parameter its two ends as well), run in parallel, the best one
    the start of the local least squares; 0: none. ``max_evaluations`` caps the model runs
    (features of every fitted target once, and the Campbell diagram once, per parameter point),
    the global stage's and the forward-difference Jacobian's included.

    Returns fitted values, bounds, intervals, correlations, identifiability, the verdict
    ('fits', 'exact', 'feasible set', 'does not fit', 'unreachable') with its one-line message,
    per-feature residuals, critical speeds and predictions (SI inside, edge units in the keys).
    """
    from scipy.optimize import least_squares
    from scipy.stats import chi2, qmc
    unknown = [n for n in fit if n not in PARAMS]
    if unknown or not fit:
        raise CalibrationError(f'--fit {",".join(fit) or "(none)"}: allowed '
                               f'{", ".join(PARAMS)}')
    critical = list(critical or [])
    used = [t for t in targets if not t.holdout]
    held = [t for t in targets if t.holdout]
    crit = [c for c in critical if not c.holdout]
    crit_held = [c for c in critical if c.holdout]
    notes = []
    left = [t for t in used if t.motion not in (None, 'period-1')]
    for t in left:
        notes.append(f'{t.label} ({t.speed_rpm:g} rpm): the measured motion is {t.motion}, its '
                     'features jump with the parameters: left out of the fit')
    used = [t for t in used if t.motion in (None, 'period-1')]
    if not used and not crit:
        raise CalibrationError('nothing left to fit to: ' + (
            'every record is held out' if not left else
            'every record fitted to is non-periodic (' + '; '.join(notes) + ')'))
    if not any(t.features for t in used) and not crit:
        raise CalibrationError('the records give no feature to fit')
    if crit and 'clearance_um' not in fit and 'interference_um' not in fit and not fits_at:
        raise CalibrationError('critical speeds need the fits the Campbell diagram is taken at')
    rotor = rotor or getattr(sim, 'rotor', None)
    p = len(fit)
    speeds = sorted({t.speed_rpm for t in targets}) + (list(CAMPBELL_SPEEDS_RPM) if critical
                                                        else [])
    lo, hi, why = _check_bounds(fit, bounds, model, speeds)
    start = current(model, vib, temperature_scale)
    nominal = nominal_fits(model)
    for k, n in enumerate(fit):
        if n in FIT_PARAMS:
            v = nominal[n]
            start[n] = 0.5 * (lo[k] + hi[k]) if v is None or not lo[k] <= v <= hi[k] else v
    for k, v in (initial or {}).items():
        if k in FIT_PARAMS and k not in fit:
            raise CalibrationError(f'--initial {k}={v:g}: {k} is not fitted (the records, a '
                                   'flag or the model file give it)')
        start[k] = PARAMS[k].check(v)
        if k in fit and not lo[fit.index(k)] <= start[k] <= hi[fit.index(k)]:
            j = fit.index(k)
            raise CalibrationError(f'--initial {k}={v:g}: outside its bounds {lo[j]:g} to '
                                   f'{hi[j]:g} ({why[j]})')
    x0 = np.array([start[n] for n in fit], dtype=float)
    x0 = np.clip(x0, lo + 1e-9 * (hi - lo), hi - 1e-9 * (hi - lo))
    scale = np.maximum(np.abs(x0), 1e-3 * (hi - lo))
    fixed = {k: v for k, v in start.items() if k not in fit and k not in FIT_PARAMS}
    base_fits = dict(fits_at or {})

    def at(x):
        values = dict(fixed, **dict(zip(fit, map(float, x))))
        m, v = apply(model, vib, values)
        return m, v, values

    runs0 = sim.evaluations
    history = []                       # (x, record predictions, crossings) of every point run

    def crossings_at(m, values):
        if not crit and not crit_held:
            return {}
        c = values.get('clearance_um', base_fits.get('clearance_um'))
        i = values.get('interference_um', base_fits.get('interference_um'))
        return crossings(rotor, m, c, i, grid)

    grid = campbell_grid(critical) if critical else CAMPBELL_SPEEDS_RPM

    def vector(preds, cross):
        r = residuals(used, preds) if used else np.zeros(0)
        rc = np.array([c.residual(crossing_for(c, cross), grid[-1]) for c in crit])
        return np.concatenate([r, rc])

    def run_points(X):
        """Residual vectors (None where the model refused or diverged) of parameter points."""
        if sim.evaluations - runs0 + len(X) > max_evaluations:
            raise _Spent
        cases = []
        for x in X:
            m, v, values = at(x)
            cases.append((m, v, _retarget(used, values)))
        if not used:                      # critical speeds only: timed below
            preds = [[] for _ in X]
            sim.evaluations += len(X)
            t_c = time.perf_counter()
        elif hasattr(sim, 'features_batch'):
            preds = sim.features_batch(cases)
        else:
            preds = []
            for c in cases:
                try:
                    preds.append(sim.features(*c))
                except ValueError as e:
                    preds.append(e)
        out = []
        for x, (m, v, tg), pr in zip(X, cases, preds):
            if isinstance(pr, Exception):
                out.append((None, pr))
                continue
            values = dict(fixed, **dict(zip(fit, map(float, x))))
            try:
                cross = crossings_at(m, values)
            except ValueError as e:
                out.append((None, e))
                continue
            history.append((np.array(x, float), pr, cross))
            if not used:
                sim.seconds.append(time.perf_counter() - t_c)
                t_c = time.perf_counter()
            out.append((vector(pr, cross), None))
            if progress:
                r = out[-1][0]
                progress(sim.evaluations, float(r @ r))
        return out

    def fun(x):
        (r, err), = run_points([x])
        if r is None:
            raise err
        return r

    # the global stage
    n_glob = (4 + 4 * p) if global_samples is None else int(global_samples)
    glob = {'samples': 0, 'failed': 0, 'best_cost': None}
    best_c = math.inf
    if n_glob > 0:
        u = qmc.LatinHypercube(d=p, seed=seed).random(n_glob)
        if p == 1:
            u = np.vstack([[0.0], u, [1.0]])
        pts = np.empty_like(u)
        for j, n in enumerate(fit):        # a wide positive range evenly in its logarithm
            if PARAMS[n].log and hi[j] > 0:
                a = max(lo[j], 1e-3 * hi[j])
                pts[:, j] = np.exp(np.log(a) + u[:, j] * (np.log(hi[j]) - np.log(a)))
                pts[u[:, j] == 0.0, j] = lo[j]
            else:
                pts[:, j] = lo[j] + u[:, j] * (hi[j] - lo[j])
        pts = np.vstack([x0[None, :], pts])
        try:
            got = run_points(list(pts))
        except _Spent:
            raise CalibrationError(f'the fit did not converge in {max_evaluations} model runs '
                                   f'(--max-evaluations; the global stage needs {len(pts)})'
                                   ) from None
        glob['samples'] = len(pts)
        errs = [e for r, e in got if r is None]
        glob['failed'] = len(errs)
        costs = [math.inf if r is None else float(r @ r) for r, _ in got]
        if all(c == math.inf for c in costs):
            raise CalibrationError(f'every point of the global stage failed, e.g. {errs[0]}')
        order = [k for k in np.argsort(costs) if costs[k] < math.inf]
        # the best global points and the start (point 0) itself, in the order of their cost
        keep = order[:LOCAL_STARTS] + ([0] if 0 in order[LOCAL_STARTS:] else [])
        starts = [pts[k].copy() for k in sorted(keep, key=lambda k: costs[k])]
        best_c = costs[order[0]]
        glob['best_cost'] = 0.5 * best_c
        if errs:
            notes.append(f'{len(errs)} of {len(pts)} global points were refused or diverged '
                         f'(e.g. {" ".join(str(errs[0]).split())[:160]})')
    else:
        starts = [x0]
    steps = 1e-3 * np.maximum(scale, 1e-2 * (hi - lo))

    def jac(x, r=None):
        """Forward differences, a step per parameter from its scale and range (scipy's
        relative steps vanish at a start of 0, e.g. a phase); the steps run together."""
        r = fun(x) if r is None else r
        X = []
        hs = []
        for i in range(x.size):
            h = steps[i] if x[i] + steps[i] <= hi[i] else -steps[i]
            xi = x.copy()
            xi[i] += h
            X.append(xi)
            hs.append(h)
        got = run_points(X)
        J = np.empty((r.size, x.size))
        for i, ((ri, err), h) in enumerate(zip(got, hs)):
            if ri is None:
                raise err
            J[:, i] = (ri - r) / h
        return J

    last = {}

    def fun_cached(x):
        r = fun(x)
        last['x'], last['r'] = x.copy(), r
        return r

    def jac_cached(x):
        r = last['r'] if 'x' in last and np.array_equal(last['x'], x) else None
        return jac(x, r)
    res, failure = None, None
    for k, x_start in enumerate(starts):   # local least squares from the best global points
        x_start = np.clip(x_start, lo + 1e-9 * (hi - lo), hi - 1e-9 * (hi - lo))
        last.clear()
        try:
            r_ = least_squares(fun_cached, x_start, jac=jac_cached, bounds=(lo, hi),
                               x_scale=scale, max_nfev=max_evaluations, method='trf')
        except _Spent:
            failure = (f'the fit did not converge in {max_evaluations} model runs '
                       '(--max-evaluations)')
            break
        except ValueError as e:             # a divergence inside the model, or bad input
            failure = f'the fit stopped: {" ".join(str(e).split())}'
            continue
        if r_.status <= 0:
            failure = (f'the fit did not converge in {sim.evaluations - runs0} model runs '
                       f'({r_.message})')
            continue
        if res is None or r_.cost < res.cost:
            res = r_
        if res.cost <= 0.5 * 1e-6 * max(res.fun.size, 1):
            break                            # an exact fit: nothing to improve
    if res is None:
        raise CalibrationError(failure)
    glob['local_starts'] = len(starts)
    x = res.x
    m_rec = int(sum(len(t.features) for t in used))
    r_rec, r_crit = res.fun[:m_rec], res.fun[m_rec:]
    J = res.jac * scale                       # per unit of each parameter's scale
    m_ = J.shape[0]
    norms = np.linalg.norm(J, axis=0)
    sv, vt = (np.linalg.svd(J / np.where(norms > 0, norms, 1.0), full_matrices=False)[1:]
              if m_ else (np.zeros(p), np.eye(p)))
    weak = set()
    collinear = set()                         # weak for a near-null direction of J
    reasons = []
    range_only = not used and bool(crit)
    if m_ < p:
        reasons.append(f'{m_} features for {p} parameters: too few to determine them')
        weak.update(fit)
    elif m_ == p and not range_only:
        reasons.append(f'{m_} features for {p} parameters: fitted exactly, nothing left to '
                       'judge the fit by')
        weak.update(fit)
    if np.any(norms == 0) and not range_only:
        for n, nv in zip(fit, norms):
            if nv == 0:
                weak.add(n)
                collinear.add(n)
                reasons.append(f'{n} does not change any feature used')
    if sv.size and sv.max() > 0 and sv.min() < IDENTIFIABLE_RATIO * sv.max():
        v = vt[-1]
        names = [n for n, c in zip(fit, v) if abs(c) > 0.3]
        weak.update(names)
        collinear.update(names)
        reasons.append(f'{" and ".join(names)} move the features together (condition '
                       f'{sv.max() / sv.min():.3g}): only a combination is determined')
    ssr = float(res.fun @ res.fun)
    ssr_rec = float(r_rec @ r_rec)
    dof = m_ - p
    chi2_red = ssr_rec / dof if dof > 0 and m_rec else None
    chi2_lim = float(chi2.ppf(CHI2_QUANTILE, dof) / dof) if dof > 0 else None
    worst = float(np.max(np.abs(r_rec))) if m_rec else 0.0
    ranges_met = bool(np.all(np.abs(r_crit) <= RANGE_MET))
    values = dict(zip(fit, map(float, x)))

    # the verdict
    bad = []
    if m_rec and dof > 0 and chi2_red > chi2_lim:
        bad.append(f'reduced chi-square {chi2_red:.3g} against the error model (limit '
                   f'{chi2_lim:.3g})')
    if m_rec and worst > (1.0 if dof <= 0 else MAX_SIGMA):
        bad.append(f'largest residual {worst:.3g} sigma')
    if not ranges_met:
        bad.append('critical speeds outside their ranges: ' + ', '.join(
            f'{c.label}' for c, rc in zip(crit, r_crit) if abs(rc) > RANGE_MET))
    unreachable = _unreachable(history, used, crit, res.fun, m_rec, fit, lo, hi, dof, grid[-1])
    feasible = None
    if range_only and p == 1 and ranges_met:
        feasible = _feasible_set(history, crit, grid[-1], run_points, notes)
        if feasible is not None:
            values[fit[0]] = 0.5 * (feasible[0] + feasible[1])
            x = np.array([values[fit[0]]])
    if unreachable:
        verdict = 'unreachable'
    elif bad:
        verdict = 'does not fit'
    elif feasible is not None:
        verdict = 'feasible set'
    elif dof <= 0 and m_rec:
        verdict = 'exact'
    else:
        verdict = 'fits'
    fit_ok = verdict in ('fits', 'exact', 'feasible set')
    if verdict == 'unreachable':
        message = 'unreachable: ' + '; '.join(u['message'] for u in unreachable)
    elif verdict == 'does not fit':
        message = 'the model does not fit the data: ' + '; '.join(bad)
    elif verdict == 'exact':
        message = (f'fitted exactly ({m_rec} features for {p} parameters): no interval, '
                   'nothing left to judge the fit by')
    elif verdict == 'feasible set':
        message = (f'every critical range met for {fit[0]} in {feasible[0]:.4g} to '
                   f'{feasible[1]:.4g}: the ranges give a set, not a point (its middle shown)')
    else:
        message = (f'fits: reduced chi-square {chi2_red:.3g}, largest residual {worst:.3g} sigma'
                   if chi2_red is not None else 'fits: every critical range met')
    cov = None
    if verdict == 'fits' and dof > 0 and not weak and m_rec:
        s2 = ssr_rec / dof
        try:                                  # in the scaled variables, then back
            cov = np.linalg.inv(J.T @ J) * s2 * np.outer(scale, scale)
        except np.linalg.LinAlgError:
            cov = None
    out = {'fitted': {}, 'fixed': fixed, 'start': {n: float(start[n]) for n in fit},
           'identifiable': not weak, 'warnings': reasons, 'notes': notes,
           'evaluations': sim.evaluations, 'cost': 0.5 * ssr, 'dof': int(dof),
           'status': res.message, 'verdict': verdict, 'fit_ok': fit_ok, 'message': message,
           'chi2_reduced': chi2_red, 'chi2_limit': chi2_lim,
           'max_abs_residual_sigma': worst if m_rec else None, 'unreachable': unreachable,
           'global': glob, 'left_out': [t.label for t in left]}
    for i, n in enumerate(fit):
        sd = math.sqrt(cov[i, i]) if cov is not None and cov[i, i] >= 0 else None
        out['fitted'][n] = {'value': values[n], 'std': sd,
                            'ci95': None if sd is None else [values[n] - 1.96 * sd,
                                                             values[n] + 1.96 * sd],
                            'identifiable': n not in weak, 'determined': n not in collinear,
                            'bounds': [float(lo[i]), float(hi[i])], 'bounds_source': why[i]}
        if feasible is not None:
            out['fitted'][n]['feasible'] = [float(feasible[0]), float(feasible[1])]
    if cov is not None:
        d = np.sqrt(np.clip(np.diag(cov), 1e-300, None))
        out['correlation'] = (cov / np.outer(d, d)).tolist()
    else:
        out['correlation'] = None
    fm, fv, vals = at(x)
    out['model'], out['vibrometer'] = fm, fv
    out['fits_at'] = {n: vals[n] for n in FIT_PARAMS if n in vals}
    u_at, h_at = _retarget(used, vals), _retarget(held, vals)
    pred = sim.features(fm, fv, u_at) if used else []
    out['residuals'] = _feature_rows(used, pred)
    out['model_motion'] = [{'record': t.label, 'speed_rpm': t.speed_rpm,
                            'motion': pr.get('motion')} for t, pr in zip(used, pred)]
    for t, pr in zip(used, pred):
        if pr.get('motion') not in (None, 'period-1'):
            notes.append(f'{t.label} ({t.speed_rpm:g} rpm): the model is {pr["motion"]} at the '
                         'optimum: its features there jump with the parameters')
    out['holdout'] = _feature_rows(held, sim.features(fm, fv, h_at)) if held else []
    if critical:
        grid = CAMPBELL_SPEEDS_RPM                  # the whole diagram, for the report
        cross = crossings_at(fm, vals)
        out['crossings'] = {f'{o:g}X': v for o, v in cross.items()}
        out['critical'] = [_critical_row(c, cross) for c in crit]
        out['critical_holdout'] = [_critical_row(c, cross) for c in crit_held]
    else:
        out['crossings'], out['critical'], out['critical_holdout'] = None, [], []
    return out


def _critical_row(c: CriticalTarget, cross: dict) -> dict:
    s_ = crossing_for(c, cross)
    r = c.residual(s_)
    return {'name': c.name, 'label': c.label, 'order': f'{c.order:g}X', 'index': c.index,
            'low_rpm': c.low, 'high_rpm': c.high, 'model_rpm': s_, 'residual_widths': r,
            'met': abs(r) <= RANGE_MET, 'source': c.source}


def _unreachable(history, used, crit, r, m_rec, fit, lo, hi, dof, top) -> list:
    """The features the fit misses (beyond MAX_SIGMA, or a range not met) whose measured value
    lies outside everything the model gave over the points run (the global stage spans the
    bounds; for one parameter its two ends included)."""
    out = []
    span = ', '.join(f'{n} {a:g} to {b:g}' for n, a, b in zip(fit, lo, hi))
    k = 0
    for t in used:
        for key, meas in sorted(t.features.items()):
            rk = r[k]
            k += 1
            limit = 1.0 if dof <= 0 else MAX_SIGMA
            if abs(rk) <= limit or key[0] == 'phase_1x':
                continue
            vals = [pr[key] for _, prs, _ in history for tt, pr in zip(used, prs)
                    if tt is t and key in pr]
            if not vals:
                continue
            a, b = min(vals), max(vals)
            sig = _sigma(key, meas)
            if meas < a - limit * sig or meas > b + limit * sig:
                out.append({'feature': key[0], 'axis': key[1], 'record': t.label,
                            'speed_rpm': t.speed_rpm, 'measured': meas / UM,
                            'reachable': [a / UM, b / UM], 'unit': 'um',
                            'message': f'{key[0]} {key[1]} at {t.speed_rpm:g} rpm measured '
                                       f'{meas / UM:.4g} um; the model reaches {a / UM:.4g} to '
                                       f'{b / UM:.4g} um for {span}'})
    for c, rc in zip(crit, r[m_rec:]):
        if abs(rc) <= RANGE_MET:
            continue
        ss = [crossing_for(c, cr) for _, _, cr in history]
        got = [s_ for s_ in ss if s_ is not None]
        where = (f'{min(got):.0f} to {max(got):.0f} rpm' if got else 'nowhere')
        if got and None in ss:
            where += f' (and none below {top:.0f} rpm)'
        if got and min(got) <= c.high and max(got) >= c.low:
            continue                     # reachable alone: missed for the sake of the others
        out.append({'feature': 'critical_speed', 'axis': c.name, 'record': c.label,
                    'speed_rpm': None, 'measured': [c.low, c.high],
                    'reachable': [min(got), max(got)] if got else None, 'unit': 'rpm',
                    'message': f'critical speed {c.name} in {c.low:g}-{c.high:g} rpm: the '
                               f"model's crossing {c.index} of {c.order:g}X lies {where} "
                               f'for {span}'})
    return out


def _feasible_set(history, crit, top, run_points, notes, iterations: int = 5):
    """For one parameter fitted to ranges alone: [a, b], the parameter values that meet every
    range (the points run, each edge refined by bisection), or None."""
    def ok(r):
        return bool(np.all(np.abs(r) <= RANGE_MET))
    pts = sorted({float(x[0]): ok(np.array([c.residual(crossing_for(c, cr), top)
                                             for c in crit]))
                  for x, _, cr in history}.items())
    good = [x for x, g in pts if g]
    if not good:
        return None
    a, b = min(good), max(good)
    if any(not g for x, g in pts if a < x < b):
        notes.append('the parameter values that meet every range are not one interval: '
                     'its hull is given')
    below = [x for x, g in pts if x < a]
    above = [x for x, g in pts if x > b]

    def refine(inside, outside):
        for _ in range(iterations):
            mid = 0.5 * (inside + outside)
            try:
                (r, err), = run_points([np.array([mid])])
            except _Spent:
                break
            if r is not None and ok(r):
                inside = mid
            else:
                outside = mid
        return inside
    if below:
        a = refine(a, max(below))
    if above:
        b = refine(b, min(above))
    return a, b


def _feature_rows(targets, predicted) -> list:
    rows = []
    for tg, pr in zip(targets, predicted):
        for (feat, axis), meas in sorted(tg.features.items()):
            sim = pr[(feat, axis)]
            phase = feat == 'phase_1x'
            err = float(_wrap_deg(sim - meas)) if phase else sim - meas
            rows.append({'record': tg.label, 'speed_rpm': tg.speed_rpm, 'feature': feat,
                         'axis': axis, 'unit': 'deg' if phase else 'um',
                         'measured': meas if phase else meas / UM,
                         'model': sim if phase else sim / UM,
                         'error': err if phase else err / UM,
                         'sigma_error': (err / _sigma((feat, axis), meas)),
                         'pct_error': None if phase or meas == 0 else 100.0 * err / meas})
    return rows


def spectra(res, targets, sim: Simulator, most: int = 4) -> list:
    """What ``spectra.png`` shows, for the first ``most`` records with a series: per record
    {'title', 'fmax' Hz (6X), 'curves': [(label, f Hz, amplitude um)]}, measured x against the
    calibrated model's (its expected value, :meth:`Simulator.series`)."""
    from ...core.analysis import amplitude_spectrum
    out = []
    for t in [t for t in targets if t.series is not None][:most]:
        _, xm, _ = t.series
        _, xs, _ = sim.series(res['model'], res['vibrometer'], t)
        curves = []
        for sig, label in ((xm, 'measured x'), (xs, 'calibrated x')):
            f, a = amplitude_spectrum(np.asarray(sig), t.sample_rate)
            curves.append((label, f, a * 1e6))
        out.append({'title': f'{t.speed_rpm:g} rpm{" (held out)" if t.holdout else ""}',
                    'fmax': 6 * t.op.speed / (2 * np.pi), 'curves': curves})
    return out


__all__ = ['PARAMS', 'FEATURES', 'Target', 'CriticalTarget', 'Simulator', 'calibrate',
           'spectra', 'record_target', 'table_targets', 'table_peaks', 'parse_critical',
           'crossings', 'features_of', 'apply', 'current', 'bounds_for', 'motion_class',
           'CalibrationError', 'EXIT_DOES_NOT_FIT']
