"""``spindle-sim calibrate``: fit what cannot be measured to measured vibrometer features, then
predict the measurements that were not used.

Targets are *features*: per record (one speed) and direction, the 1X amplitude and phase, the 2X
amplitude, the maximum amplitude (half the fluctuation range) and the peak-to-peak range, all
computed by :func:`.core.measure.signal_summary` (``analyze``'s function: median-averaging filter,
exact harmonic fit) on the measured record and on the simulated one alike, over the same window
after the transient. A table of measured values per speed can stand in for records.

The simulated record is the node's vibrometer signal without its random noise: the model
(``rotor`` at ``station``) integrated from the static equilibrium at the record's speed and fits,
through :class:`.core.vibrometer.Vibrometer` (runout and speckle phase-locked to the shaft angle,
low-pass, quantization). Parameters are fitted by ``scipy.optimize.least_squares`` (trust region,
bounds from the validators) on residuals scaled by an error model (1 % of the measured value plus
a floor); confidence intervals and correlations follow from the Jacobian at the optimum, and a
parameter the data cannot determine (a near-null direction of the scaled Jacobian, or fewer
features than parameters) is reported as not identifiable, with no interval.

Compute only (no plots, no files): :mod:`.cli.calibrate` draws and writes.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace

import numpy as np

from .core.measure import signal_summary
from .core.params import GMM, INPUT_RANGES, RPM, UM, OperatingPoint, SpindleModel, check_range
from .core.vibrometer import Vibrometer
from .engine.settings import SPEC as _SPEC
from .engine.worker import MAX_SUBSTEPS

FEATURES = ('amplitude_1x', 'phase_1x', 'amplitude_2x', 'max_amplitude', 'p2p')
PHASE_SIGMA_DEG = 1.0          # error model: a phase residual of 1 deg weighs as 1 sigma
REL_SIGMA = 0.01               # amplitudes: 1 % of the measured value ...
FLOOR_SIGMA = 0.01 * UM        # ... plus 10 nm for harmonics (a fit over many revolutions)
EXTREME_FLOOR_SIGMA = 0.1 * UM  # ... plus 100 nm for max amplitude and p-p: extremes of a
#                                 signal carry its noise (the node's vibrometer: 14 nm rms)
IDENTIFIABLE_RATIO = 1e-3      # smallest / largest singular value of the normalised Jacobian


@dataclass(frozen=True)
class Param:
    """A fittable parameter at the edge (its unit in its name) and its bounds; :func:`apply`
    says what it changes."""

    name: str
    low: float
    high: float

    def check(self, value: float) -> float:
        return check_range(self.name, value, self.low, self.high, '')


PARAMS = {p.name: p for p in (
    Param('unbalance_gmm', *INPUT_RANGES['unbalance_gmm'][:2]),
    Param('unbalance_phase_deg', -360.0, 360.0),       # ahead of the shaft's reference
    Param('damping_loss_factor', 1e-4, 0.5),           # eta: C_r = eta K_r / w
    Param('pedestal_damping', 0.0, 100.0),             # beta_b, us: C_b = beta_b K_b
    # the node's ranges, from its one validator's table
    Param('temperature_scale', _SPEC['temperature_scale'].low, _SPEC['temperature_scale'].high),
    Param('runout_um', _SPEC['vibrometer.runout_um'].low, _SPEC['vibrometer.runout_um'].high),
)}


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
                'p2p': a['range']}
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
                  float(tt[-1] - tt[0]), filter_window, (tt, x, y), referenced)


TABLE_COLUMNS = {'amplitude_1x_um': 'amplitude_1x', 'phase_1x_deg': 'phase_1x',
                 'amplitude_2x_um': 'amplitude_2x', 'max_amplitude_um': 'max_amplitude',
                 'p2p_um': 'p2p'}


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


def _features_task(sim: Simulator, model, vib, target: Target) -> dict:
    t, x, y = sim.series(model, vib, target)
    s = signal_summary(x, y, target.sample_rate, target.op.speed / (2 * math.pi),
                       target.filter_window)
    return features_of(s, sorted({k for k, _ in target.features}))


def _simulate(rotor, station, model, vib, target: Target, transient: float):
    fs = target.sample_rate
    if target.window is not None:
        i0, i1 = int(round(target.window[0] * fs)), int(round(target.window[1] * fs))
    else:
        i0 = int(round(transient * fs)) + 1
        i1 = i0 + int(round(target.duration * fs))
    system = rotor.build(model, target.op)
    rest = rotor.equilibrium(system)
    sub = rotor.substeps(system, rest, 1.0 / fs, MAX_SUBSTEPS)   # the node's
    dt = 1.0 / (fs * sub)
    system = rotor.prepare(system, rest, dt)       # (the exponential integrator's modes, step)
    y = rest.copy()
    states = np.empty((i1, rotor.n_state))
    status, done = rotor.integrate(y, dt, i1 * sub, 0.0, target.op.speed, 0.0,
                                   system, states, sub, rotor.new_history())
    if status != 0:
        raise rotor.diverged(status, done * dt, y)
    pos = rotor.probe(states, station) - rotor.probe(rest[None, :], station)
    t = np.arange(1, i1 + 1) / fs
    meas = Vibrometer(replace(vib, sample_rate=fs)).process(pos[:, 0], pos[:, 1],
                                                            target.op.speed * t)
    k = slice(max(i0 - 1, 0), i1)
    return t[k], meas[0, k], meas[1, k]


# --- the fit ------------------------------------------------------------------------------------
def _wrap_deg(d):
    return (np.asarray(d) + 180.0) % 360.0 - 180.0


def residuals(targets, predicted) -> np.ndarray:
    """Scaled residuals, feature by feature (the order of :func:`residual_keys`)."""
    out = []
    for tg, pr in zip(targets, predicted):
        for key, meas in sorted(tg.features.items()):
            sim = pr[key]
            if key[0] == 'phase_1x':
                out.append(float(_wrap_deg(sim - meas)) / PHASE_SIGMA_DEG)
            else:
                floor = EXTREME_FLOOR_SIGMA if key[0] in ('max_amplitude', 'p2p') else \
                    FLOOR_SIGMA
                out.append((sim - meas) / (REL_SIGMA * abs(meas) + floor))
    return np.asarray(out)


def residual_keys(targets) -> list:
    return [(tg.label, tg.speed_rpm, k) for tg in targets for k in sorted(tg.features)]


class CalibrationError(ValueError):
    """A calibration that cannot be done or did not converge (one line, names the cause)."""


class _Spent(Exception):
    """The fit's model runs are used up."""


def calibrate(model, vib, targets, fit, initial=None, sim: Simulator = None, progress=None,
              max_evaluations: int = 200, temperature_scale: float = 1.0) -> dict:
    """Fit the parameters named in ``fit`` to the non-holdout ``targets``; predict the holdouts.

    ``model`` has the temperature rises of its file; ``temperature_scale`` (the node's
    parameter, e.g. of the records' params file) scales them, as :func:`apply` does: the fit
    starts from ``apply(model, vib, current(model, vib, temperature_scale))``.

    ``max_evaluations``: model runs (features of every fitted target, once) the fit may make,
    the forward-difference Jacobian's (one per fitted parameter) included; the predictions at
    the optimum come on top.

    Returns fitted values, intervals, correlations, identifiability, per-feature residuals and
    predictions (SI inside, edge units in the keys)."""
    from scipy.optimize import least_squares
    unknown = [n for n in fit if n not in PARAMS]
    if unknown or not fit:
        raise CalibrationError(f'--fit {",".join(fit) or "(none)"}: allowed '
                               f'{", ".join(PARAMS)}')
    used = [t for t in targets if not t.holdout]
    held = [t for t in targets if t.holdout]
    if not used:
        raise CalibrationError('every record is held out: nothing left to fit to')
    start = current(model, vib, temperature_scale)
    start.update({k: PARAMS[k].check(v) for k, v in (initial or {}).items()})
    x0 = np.array([start[n] for n in fit], dtype=float)
    lo = np.array([PARAMS[n].low for n in fit])
    hi = np.array([PARAMS[n].high for n in fit])
    x0 = np.clip(x0, lo + 1e-9 * (hi - lo), hi - 1e-9 * (hi - lo))
    scale = np.maximum(np.abs(x0), 1e-3 * (hi - lo))
    fixed = {k: v for k, v in start.items() if k not in fit}

    def at(x):
        return apply(model, vib, dict(fixed, **dict(zip(fit, map(float, x)))))

    runs0 = sim.evaluations

    def fun(x):
        if sim.evaluations - runs0 >= max_evaluations:   # the Jacobian's runs count too
            raise _Spent
        m, v = at(x)
        r = residuals(used, sim.features(m, v, used))
        if progress:
            progress(sim.evaluations, float(r @ r))
        return r

    if not any(t.features for t in used):
        raise CalibrationError('the records give no feature to fit')
    steps = 1e-3 * np.maximum(scale, 1e-2 * (hi - lo))

    def jac(x, r=None):
        """Forward differences, a step per parameter from its scale and range (scipy's
        relative steps vanish at a start of 0, e.g. a phase)."""
        r = fun(x) if r is None else r
        J = np.empty((r.size, x.size))
        for i in range(x.size):
            h = steps[i] if x[i] + steps[i] <= hi[i] else -steps[i]
            xi = x.copy()
            xi[i] += h
            J[:, i] = (fun(xi) - r) / h
        return J

    last = {}

    def fun_cached(x):
        r = fun(x)
        last['x'], last['r'] = x.copy(), r
        return r

    def jac_cached(x):
        r = last['r'] if 'x' in last and np.array_equal(last['x'], x) else None
        return jac(x, r)
    try:
        res = least_squares(fun_cached, x0, jac=jac_cached, bounds=(lo, hi), x_scale=scale,
                            max_nfev=max_evaluations, method='trf')
    except _Spent:
        raise CalibrationError(f'the fit did not converge in {max_evaluations} model runs '
                               '(--max-evaluations)') from None
    except ValueError as e:                 # a divergence inside the model, or bad input
        raise CalibrationError(f'the fit stopped: {e}') from None
    if res.status <= 0:
        raise CalibrationError(f'the fit did not converge in {sim.evaluations - runs0} model '
                               f'runs ({res.message})')
    x = res.x
    J = res.jac * scale                       # per unit of each parameter's scale
    m_, p_ = J.shape
    norms = np.linalg.norm(J, axis=0)
    sv, vt = (np.linalg.svd(J / np.where(norms > 0, norms, 1.0), full_matrices=False)[1:]
              if m_ else (np.zeros(p_), np.eye(p_)))
    weak = set()
    reasons = []
    if m_ <= p_:
        reasons.append(f'{m_} features for {p_} parameters: nothing left to judge the fit by')
        weak.update(fit)
    if np.any(norms == 0):
        for n, nv in zip(fit, norms):
            if nv == 0:
                weak.add(n)
                reasons.append(f'{n} does not change any feature used')
    if sv.size and sv.max() > 0 and sv.min() < IDENTIFIABLE_RATIO * sv.max():
        v = vt[-1]
        names = [n for n, c in zip(fit, v) if abs(c) > 0.3]
        weak.update(names)
        reasons.append(f'{" and ".join(names)} move the features together (condition '
                       f'{sv.max() / sv.min():.3g}): only a combination is determined')
    ssr = float(res.fun @ res.fun)
    dof = m_ - p_
    cov = None
    if dof > 0 and not weak:
        s2 = ssr / dof
        try:                                  # in the scaled variables, then back
            cov = np.linalg.inv(J.T @ J) * s2 * np.outer(scale, scale)
        except np.linalg.LinAlgError:
            cov = None
    values = dict(zip(fit, map(float, x)))
    out = {'fitted': {}, 'fixed': fixed, 'start': {n: float(start[n]) for n in fit},
           'identifiable': not weak, 'warnings': reasons, 'evaluations': sim.evaluations,
           'cost': 0.5 * ssr, 'dof': int(dof), 'status': res.message}
    for i, n in enumerate(fit):
        sd = math.sqrt(cov[i, i]) if cov is not None and cov[i, i] >= 0 else None
        out['fitted'][n] = {'value': values[n], 'std': sd,
                            'ci95': None if sd is None else [values[n] - 1.96 * sd,
                                                             values[n] + 1.96 * sd],
                            'identifiable': n not in weak}
    if cov is not None:
        d = np.sqrt(np.clip(np.diag(cov), 1e-300, None))
        out['correlation'] = (cov / np.outer(d, d)).tolist()
    else:
        out['correlation'] = None
    fm, fv = at(x)
    out['model'], out['vibrometer'] = fm, fv
    out['residuals'] = _feature_rows(used, sim.features(fm, fv, used))
    out['holdout'] = _feature_rows(held, sim.features(fm, fv, held)) if held else []
    return out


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
                         'pct_error': None if phase or meas == 0 else 100.0 * err / meas})
    return rows


__all__ = ['PARAMS', 'FEATURES', 'Target', 'Simulator', 'calibrate', 'record_target',
           'table_targets', 'features_of', 'apply', 'current', 'CalibrationError']
