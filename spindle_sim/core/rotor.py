"""The rotor-model interface: what the engine, the sweeps and fit design need of a rotor model.

A rotor model turns the spindle data (:class:`~.params.SpindleModel`) and an operating point
into a *system*: an opaque, immutable object that its own compiled integrator runs. Everything
else talks to the model only through this interface, so a second model (a flexible rotor, say)
plugs in without touching the engine, the node or the sweeps:

=========================  ==================================================================
method                     what it gives
=========================  ==================================================================
``dof_names``              names of the position coordinates; the state is positions then
                           velocities, ``n_state = 2 * len(dof_names)``
``stations``               axial stations the probe (vibrometer) can look at; first = default
``build``                  the system at one operating point (exact fit models), or with the
                           inner-ring stiffness from a table (``inner``), for ramps
``build_many``             systems for many operating points (sweeps)
``equilibrium``            static rest state under gravity (velocities zero)
``start_state``            the initial state of a named start ('equilibrium', 'centre')
``natural_frequencies``    damped natural frequencies (Hz) linearised about a state
``check_step`` /           refuse an RK4 step the linearised system cannot take / the number
``substeps``               of RK4 steps per sample that it can
``integrate``              compiled fixed-step block integrator (releases the GIL); a
                           multistep one continues from a ``history`` (:meth:`new_history`);
                           an optional external bearing force pair per sample (``force=``)
``integrators`` /          the integrators a model has (first = its default) / the one this
``integrator``             instance runs (``rotor_model(..., integrator=)``)
``prepare``                the system made ready to integrate about its rest state (the
                           flexible rotor's modal transform: the retune worker calls it)
``simulate``               a checked run from a start state as a Trajectory (built on it)
``run_cases``              parallel once-per-revolution runs of many systems (sweeps)
``continue_cases``         parallel continuations of many cases, states kept (fit design 1X)
``probe``                  (N, 2) displacement (x, y) the probe sees at a station, from states
``probe_rows``             the state's coordinates of the probe's (x, y) and velocities: all
                           the engine needs per sample (``integrate(..., rows=)``)
``orbit_size``             the probe orbit's extent from a sweep case's position extrema
``with_unbalance``         the same system with another unbalance (no rebuild; shared: a
                           model names where its kernels keep it, ``unbalance_index``)
``supports``               per-side support values for diagnostics (SI; shared)
=========================  ==================================================================
"""

from __future__ import annotations

import abc
from dataclasses import replace

import numpy as np

from . import DEFAULT_ROTOR, SWEEP_ROTOR  # noqa: F401  (re-exported)

STATUS_OK = 0
INTEGRATORS = ('auto', 'exponential', 'rk4')    # 'auto': the model's default (its first)


class RotorModel(abc.ABC):
    """Interface of a rotor model; see the module docstring for the contract."""

    name: str = ''
    dof_names: tuple = ()
    stations: tuple = ()
    integrators: tuple = ('rk4',)
    integrator: str = 'rk4'

    def use_integrator(self, name: str = 'auto') -> 'RotorModel':
        """Run with the integrator ``name`` ('auto': the model's default); ValueError naming
        the allowed ones. Returns self."""
        if name == 'auto':
            name = self.integrators[0]
        if name not in self.integrators:
            raise ValueError(f'integrator={name!r}: allowed auto, {", ".join(self.integrators)} '
                             f'for the {self.name} rotor model')
        self.integrator = name
        return self

    def new_history(self):
        """A multistep history for :meth:`integrate` (None: the integrator needs none)."""
        return None

    def prepare(self, system, rest, dt: float | None = None):
        """``system`` made ready to integrate about ``rest`` with steps ``dt`` (default: as it
        is)."""
        return system

    @property
    def n_dof(self) -> int:
        return len(self.dof_names)

    @property
    def n_state(self) -> int:
        return 2 * len(self.dof_names)

    def station(self, name: str | None) -> str:
        """The probe station ``name`` (default: the first), ValueError naming the allowed."""
        if name is None:
            return self.stations[0]
        if name not in self.stations:
            raise ValueError(f'probe_station={name!r}: allowed {", ".join(self.stations)} '
                             f'for the {self.name} rotor model')
        return name

    @abc.abstractmethod
    def build(self, model, op, inner=None):
        """System at ``op``; ``inner(side, speed) -> k_r`` of one bearing replaces the exact
        inner-ring solve when given."""

    @abc.abstractmethod
    def build_many(self, model, ops, tables: bool = True) -> list:
        """Systems for many operating points."""

    @abc.abstractmethod
    def equilibrium(self, system) -> np.ndarray:
        """Static rest state (n_state,) under gravity, no unbalance."""

    @abc.abstractmethod
    def start_state(self, system, start: str, rest: np.ndarray | None = None) -> np.ndarray:
        """Initial state for ``start``; ``rest`` is the equilibrium when already known."""

    @abc.abstractmethod
    def natural_frequencies(self, system, rest: np.ndarray) -> np.ndarray:
        """Damped natural frequencies (Hz, ascending) linearised about ``rest``."""

    @abc.abstractmethod
    def check_step(self, system, rest: np.ndarray, dt: float) -> None:
        """ValueError naming step_s and the allowed step when RK4 cannot take ``dt``."""

    @abc.abstractmethod
    def substeps(self, system, rest: np.ndarray, sample_period: float, most: int) -> int:
        """Fewest RK4 steps per sample (<= ``most``) that the linearised system allows."""

    @abc.abstractmethod
    def integrate(self, y, dt, nsteps, phase0, omega, alpha, system, out, stride,
                  history=None, force=None, rows=None):
        """Advance ``y`` in place by ``nsteps`` steps; every ``stride``-th state into ``out``.
        ``history`` (of :meth:`new_history`) lets a multistep integrator continue the previous
        call of a run. Returns (status, steps done); status 0 is ok.

        ``force`` (optional, (rows, 4), N): the external force input, (fx, fy) on the shaft at
        the front and at the rear bearing, the same taken off that side's outer ring (a
        bearing's internal force pair, e.g. a defect's, :mod:`.bearing_faults`); row r acts,
        constant, over steps [r * stride, (r + 1) * stride): one row per output sample. None or
        no rows: the unforced kernel, bit for bit.

        ``rows`` (optional): only these coordinates of each state into ``out`` (N, len(rows)),
        the same values as the full state's columns, bit for bit (None: all); ``y`` is the
        whole state at the end all the same. An integrator that makes the whole state at every
        step anyway takes the columns (:meth:`_rows_of`); the flexible rotor's exponential one
        makes only these (:meth:`probe_rows`: what the engine needs per sample)."""

    def _rows_of(self, integrate, rows, out, *args):
        """``integrate`` (this model's, rows=None) into a whole-state buffer, then the columns
        ``rows`` of it into ``out``: for integrators that make the whole state per step."""
        y, dt, nsteps, phase0, omega, alpha, system, stride, history, force = args
        full = np.empty((out.shape[0], self.n_state))
        status, done = integrate(y, dt, nsteps, phase0, omega, alpha, system, full, stride,
                                 history, force)
        out[:] = full[:, np.asarray(rows, dtype=np.int64)]
        return status, done

    def probe_rows(self, station: str | None = None) -> tuple:
        """The state's coordinates of the probe's (x, y) and of their velocities, in that
        order: all the engine needs of each sample (:meth:`probe` and :meth:`probe_velocity`
        of a state are these columns)."""
        i = self.probe_index(station)
        nd = self.n_dof
        return (i, i + 1, nd + i, nd + i + 1)

    @abc.abstractmethod
    def good_rows(self, steps: int, stride: int) -> int:
        """Rows of ``out`` that hold good states when a run stopped after ``steps``."""

    @abc.abstractmethod
    def diverged(self, status: int, time: float, state: np.ndarray) -> ValueError:
        """The exception describing a run that stopped with ``status`` at ``time``."""

    @abc.abstractmethod
    def run_cases(self, systems, starts, n_rev: int, n_skip: int, dt: float, threads=None):
        """(sections (S, K, n_state), extrema (S, 3, n_dof): min, max and mean of each position
        over the same samples, status (S,), steps (S,))."""

    def simulate(self, system, duration: float, dt: float, start='equilibrium',
                 phase0: float = 0.0, stride: int = 1):
        """Integrate ``duration`` s at the system's speed from ``start`` (a name of
        :meth:`start_state` or a state), after :meth:`check_step`: a :class:`.dynamics.Trajectory`
        of every ``stride``-th state; :meth:`diverged`'s error if the run blows up."""
        from .dynamics import Trajectory
        if not dt > 0:
            raise ValueError(f'step_s={dt!r} must be positive')
        rest = self.equilibrium(system)
        self.check_step(system, rest, dt)
        y = (self.start_state(system, start, rest) if isinstance(start, str)
             else np.array(start, dtype=float))
        nsteps = int(round(duration / dt))
        out = np.empty((nsteps // stride, self.n_state))
        status, done = self.integrate(y, dt, nsteps, phase0, system.speed, 0.0, system, out,
                                      stride)
        if status != 0:
            raise self.diverged(status, done * dt, y)
        return Trajectory(t=(np.arange(out.shape[0]) + 1) * dt * stride, states=out,
                          speed=system.speed, dt=dt, stride=stride, phase0=phase0,
                          y_eq=np.array(rest[:self.n_dof]), dof_names=tuple(self.dof_names))

    def continue_cases(self, systems, starts, dt: float, nsteps, strides, threads=None):
        """Continue many cases at constant speed from ``starts`` (S, n_state): every
        ``strides[i]``-th state of ``nsteps[i]`` RK4 steps. (states (S, rows, n_state),
        status (S,), -1 where ``nsteps[i]`` is 0). This default runs them one after the other
        through :meth:`integrate` (systems of :meth:`build_many` with ``tables=True``); a model
        may run them in parallel."""
        nsteps = np.asarray(nsteps, dtype=np.int64)
        strides = np.asarray(strides, dtype=np.int64)
        rows = nsteps // strides
        out = np.zeros((len(systems), int(rows.max(initial=1)) or 1, self.n_state))
        status = np.full(len(systems), -1, dtype=np.int64)
        for i, system in enumerate(systems):
            if nsteps[i] > 0:
                y = np.array(starts[i], dtype=float)
                status[i] = self.integrate(y, dt, int(nsteps[i]), 0.0, system.speed, 0.0,
                                           system, out[i], int(strides[i]))[0]
        return out, status

    @abc.abstractmethod
    def probe(self, states: np.ndarray, station: str | None = None) -> np.ndarray:
        """(N, 2) displacement (x, y), m, at ``station`` for states (N, n_state)."""

    def probe_index(self, station: str | None = None) -> int:
        """Coordinate of ``station``'s x (its y is the next): both models keep every station's
        (x, y) as coordinates 2k, 2k + 1, k its place in :attr:`stations`."""
        return 2 * self.stations.index(self.station(station))

    def integrator_cached(self) -> bool | None:
        """Whether the compiled integrator is in numba's cache (None: cannot tell): a first
        start compiles it, ~10-40 s."""
        return None

    def orbit_size(self, extrema: np.ndarray, station: str | None = None) -> float:
        """The orbit's extent at the probe (m) from a case's position extrema (2, n_dof)."""
        i = self.probe_index(station)
        return float(np.max(extrema[1, i:i + 2] - extrema[0, i:i + 2]))

    def probe_velocity(self, states: np.ndarray, station: str | None = None) -> np.ndarray:
        """(N, 2) velocity, m/s, at ``station`` (the probe map is linear in the positions)."""
        nd = self.n_dof
        v = np.zeros_like(states)
        v[:, :nd] = states[:, nd:]
        return self.probe(v, station)

    # the place of the unbalance (kg m) in a system's packed ``params`` (each model's kernels)
    unbalance_index: int | None = None

    def _supports(self, model, op, inner) -> tuple:
        """SupportStiffness of both sides at ``op``; k_r exact or from ``inner(side, speed)``
        (both models' supports are the same fit models: :mod:`.stiffness`)."""
        from .stiffness import SIDES, support_stiffness
        return tuple(support_stiffness(model, side, op, None if inner is None else
                                       inner(side, op.speed)) for side in SIDES)

    def with_unbalance(self, system, unbalance: float):
        """``system`` with unbalance ``unbalance`` (kg m): its packed ``params`` with
        :attr:`unbalance_index` replaced (no rebuild)."""
        if self.unbalance_index is None:
            raise NotImplementedError(f'{type(self).__name__}: no unbalance_index')
        p = system.params.copy()
        p[self.unbalance_index] = unbalance
        return replace(system, params=p)

    def supports(self, system) -> dict:
        """{side: {'K_r', 'K_b', 'C_r', 'C_b', 'clearance'}} in SI, for diagnostics (from the
        system's ``supports``, the SupportStiffness it was built with)."""
        return {s.side: dict(K_r=s.K_r, K_b=s.K_b, C_r=s.C_r, C_b=s.C_b, clearance=s.clearance)
                for s in system.supports}


def kernel_cached(dispatcher) -> bool | None:
    """Whether numba's on-disk cache holds an index for a ``cache=True`` kernel."""
    import os
    try:
        return os.path.exists(dispatcher._cache._cache_file._index_path)    # numba internals
    except AttributeError:                              # another numba: cannot tell
        return None


_MODELS = {}
# where each model registers itself: imported when the model is first asked for, so that using
# one model never imports (nor compiles) another
_MODULES = {'lumped': 'spindle_sim.core.lumped', 'flexible': 'spindle_sim.core.flexible.model'}


def register(cls):
    """Class decorator: make a RotorModel available by its ``name``."""
    _MODELS[cls.name] = cls
    return cls


def rotor_model(name: str = SWEEP_ROTOR, model=None, integrator: str = 'auto') -> RotorModel:
    """The rotor model called ``name`` for the SpindleModel ``model`` (default: the configured
    one; only the flexible rotor's size depends on it) running ``integrator`` ('auto': the
    model's default), ValueError naming the allowed ones.

    ``name`` defaults to :data:`SWEEP_ROTOR` ('lumped'), the default of the core's analyses and
    the paper-figure commands, not to :data:`DEFAULT_ROTOR` ('flexible') of the vibrometer
    paths (node, simulate, spectrum, orbit), which always name theirs: the table of defaults
    (``core.params.DEFAULTS``, row ``sweep_rotor_model``) says why."""
    if name not in _MODULES:
        raise ValueError(f'rotor_model={name!r}: allowed {", ".join(rotor_models())}')
    if integrator not in INTEGRATORS:
        raise ValueError(f'integrator={integrator!r}: allowed {", ".join(INTEGRATORS)}')
    if name not in _MODELS:
        import importlib
        importlib.import_module(_MODULES[name])
    rotor = _MODELS[name]() if model is None else _MODELS[name](model=model)
    return rotor.use_integrator(integrator)


def rotor_models() -> tuple:
    """The names of the rotor models."""
    return tuple(sorted(_MODULES))


__all__ = ['DEFAULT_ROTOR', 'SWEEP_ROTOR', 'RotorModel', 'register', 'rotor_model',
           'rotor_models', 'STATUS_OK', 'INTEGRATORS']
