"""One operating point, run the one way: the step rule, the system made ready, the integration.

Every path that runs an operating point goes through here: the node and ``simulate --out``
(the stiffness worker's builds, :class:`.integrator.Integrator`), the analyses ``simulate``,
``spectrum``, ``orbit`` and the paper-figure analogues of ``figures`` (:func:`.headless.steady`,
the same integrator); ``calibrate``, the phase portraits of ``figures`` (Fig. 10) and the phase
trajectory of ``poincare --output`` (:func:`run_point`, whole states). The step rule,
:func:`check_step`:

* ``step_s`` (the sample period, 1 / ``sample_rate_hz``) within 1e-6 to 1e-3 s
  (:data:`spindle_sim.core.params.RUN_RANGES`);
* the rotor integrates each sample in the fewest RK4 steps (at most :data:`MAX_SUBSTEPS`) that
  its linearised system allows (``rotor.substeps``); a sample period that needs more is
  refused, naming the limit (:func:`check_substeps`), unless the flexible rotor's exponential
  integrator takes the step;
* where messages are made of the samples (the node, ``simulate --out``), the sample rate is
  also a whole multiple of ``publish_rate_hz`` and ``decimated_rate_hz``
  (:func:`check_stream_rates`; the node's validator checks the same).

``sweep`` commands (``poincare``, ``bifurcation``, ``fitmap``) run many points in the core's
parallel once-per-revolution kernels, at the RK4 step ``step_s`` itself, refused by the rotor's
own ``check_step`` where it cannot take it.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from ..core.params import RPM, RUN_RANGES, check_range

MAX_SUBSTEPS = 16              # RK4 steps per sample at most
STREAM_RATES = ('publish_rate_hz', 'decimated_rate_hz')


def check_step(step_s) -> float:
    """The sample rate (Hz) of ``step_s`` (s), ValueError naming it and the allowed range."""
    step = check_range('step_s', step_s, *RUN_RANGES['step_s'])
    return float(round(1.0 / step, 6))


def check_stream_rates(step_s, fs: float, values: dict) -> None:
    """Refuse a sample rate ``fs`` (of ``step_s``) that is not a whole multiple of the message
    rates of ``values`` (samples per block, per decimated sample)."""
    for k in STREAM_RATES:
        ratio = fs / values[k]
        if abs(ratio - round(ratio)) > 1e-9 * ratio:
            raise ValueError(f'step_s={step_s:g}: the sample rate {fs:g} Hz must be a whole '
                             f'multiple of {k} = {values[k]:g} Hz (e.g. step_s 1e-5, 5e-6, '
                             '2e-5)')


@dataclass(frozen=True)
class Prepared:
    """A system ready to integrate at one operating point, with what the engine reports."""

    system: object
    rest: np.ndarray           # static equilibrium (or the reused one of a ramp build)
    natural_hz: np.ndarray     # damped natural frequencies about ``rest``
    substeps: int              # RK4 steps per sample


def prepare_point(rotor, model, op, sample_period: float, inner=None, rest=None,
                  full: bool = True) -> Prepared:
    """Build ``rotor`` at ``op`` (``inner``: the inner-ring stiffness from a table, a ramp's
    build; ``rest``: an equilibrium to reuse then), its rest, natural frequencies, the RK4
    steps per sample and the integrator's own preparation about the rest (the flexible rotor's
    modal transform; for a ``full`` build also its internal step)."""
    system = rotor.build(model, op, inner)
    rest = rotor.equilibrium(system) if full or rest is None else rest
    nat = rotor.natural_frequencies(system, rest)
    sub = rotor.substeps(system, rest, sample_period, MAX_SUBSTEPS)
    system = rotor.prepare(system, rest, sample_period / sub if full else None)
    return Prepared(system, rest, nat, sub)


def check_substeps(rotor, prepared: Prepared, sample_period: float) -> None:
    """Refuse a sample period the rotor cannot integrate in :data:`MAX_SUBSTEPS` RK4 steps
    (where the exponential integrator does not take the step instead)."""
    if prepared.substeps < MAX_SUBSTEPS:
        return
    dt = sample_period / MAX_SUBSTEPS
    runs_exponential = getattr(rotor, 'runs_exponential', None)
    if runs_exponential is not None and runs_exponential(prepared.system, dt):
        return
    try:
        rotor.check_step(prepared.system, prepared.rest, dt)
    except ValueError as e:
        why = str(e).split(' is too large: ', 1)[-1]
        limit = re.search(r'allow(?:ed)? steps? up to ([0-9.eE+-]+) s', why)
        if limit:
            top = MAX_SUBSTEPS * float(limit.group(1))
            allowed = f'allowed step_s up to {top:.3g} s (sample_rate_hz from {1.0 / top:.4g})'
        else:
            allowed = f'allowed: a step_s that {MAX_SUBSTEPS} RK4 steps can take'
        speed = prepared.system.speed / RPM
        raise ValueError(
            f'step_s={sample_period:g} (sample_rate_hz={1.0 / sample_period:g}) is too large '
            f'for the {rotor.name} rotor at {speed:g} rpm: a sample takes at most '
            f'{MAX_SUBSTEPS} RK4 steps, here of {dt:.3g} s, and {why}; {allowed}') from None


def run_point(rotor, model, op, sample_rate: float, samples: int, start=None) -> tuple:
    """Integrate ``samples`` samples at ``sample_rate`` (Hz) from ``start`` (default: the
    static equilibrium; a name of the rotor's ``start_state``, 'equilibrium' or 'centre', or a
    state) at the constant speed of ``op``, as the engine does: (states (samples, n_state),
    rest). ValueError for a refused step (:func:`check_step`, :func:`check_substeps`), the
    rotor's divergence error if the run blows up."""
    check_step(1.0 / sample_rate)
    fs = float(sample_rate)
    prep = prepare_point(rotor, model, op, 1.0 / fs)
    check_substeps(rotor, prep, 1.0 / fs)
    sub = prep.substeps
    dt = (1.0 / fs) / sub               # the step prepare_point prepared for
    if start is None:
        y = prep.rest.copy()
    elif isinstance(start, str):
        y = rotor.start_state(prep.system, start, prep.rest)
    else:
        y = np.array(start, dtype=float)
    states = np.empty((samples, rotor.n_state))
    status, done = rotor.integrate(y, dt, samples * sub, 0.0, op.speed, 0.0, prep.system,
                                   states, sub, rotor.new_history())
    if status != 0:
        raise rotor.diverged(status, done * dt, y)
    return states, prep.rest


__all__ = ['MAX_SUBSTEPS', 'check_step', 'check_stream_rates', 'Prepared', 'prepare_point',
           'check_substeps', 'run_point']
