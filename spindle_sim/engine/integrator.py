"""The integrating half of the engine: blocks of samples, ramps, changes at block boundaries.

Sample n (n = 1, 2, ...) is the state after n sample periods of simulated time, at t = n / fs.
Every change takes effect at a block boundary:

* speed ramps at ``spindle_acceleration_rpm_s`` with a continuous unbalance phase; the system
  is retuned ahead of the speed every ``RETUNE_RPM`` and exactly (new equilibrium) once the
  speed has landed;
* the fits and the other stiffness inputs (:data:`RAMPED`) ramp too: the system is rebuilt in
  steps no larger than :data:`RAMP_STEP`, one step per chunk of blocks, so the rings are never
  pressed into a bore that has just shrunk under them (a jump from a 30 um to a 4 um clearance
  would put them 26 um into it);
* the unbalance acts at once (a force, no geometry).

A multistep integrator (the flexible rotor's exponential Adams) keeps its history in
``self.history`` from one segment to the next; it starts again by itself wherever the system, the
state or the speed do not continue the previous segment (a retune, a reset, a perturbation).

Retunes are built by a worker thread when paced (``sync=False``: the loop never waits) and in
line when running as fast as possible (``sync=True``: deterministic, what the headless paths and
``real_time_factor`` 0 use). A run that diverges anyway is reported, reset to the static
equilibrium and goes on.
"""

from __future__ import annotations

import math
import queue
import threading
from dataclasses import dataclass, field

import numpy as np

from ..core.params import RPM
from . import settings as S
from .point import Prepared, check_substeps
from .worker import BuildRequest, Built, StiffnessWorker

# blocks integrated and measured together at real_time_factor 0 (here, not in pipeline.py,
# so that the headless analysis does not import the message encoders)
CHUNK_BLOCKS = 8
RETUNE_RPM = 50.0              # during a speed ramp, a new system every this many rpm
# the most a ramped parameter changes per rebuild (edge units)
# (temperature_scale 0 to 3 moves the effective clearances by ~0.5-1.3 um at these speeds)
RAMP_STEP = {'clearance_um': 0.5, 'interference_um': 2.0, 'preload_n': 250.0,
             'temperature_scale': 0.15}
RAMPED = tuple(RAMP_STEP)


def os_thread_name(name: str) -> None:
    """Name the calling thread for the operating system too (Linux: /proc/<pid>/task/*/comm,
    15 characters; what ``top -H`` and ``bench_node``'s per-thread CPU show); elsewhere
    nothing."""
    try:
        import ctypes
        libc = ctypes.CDLL(None)
        libc.prctl(15, name.encode()[:15], 0, 0, 0)          # PR_SET_NAME
    except (OSError, AttributeError):
        pass


@dataclass
class RawBlock:
    """Integrated samples of one chunk, and what the measuring side needs to know of them."""

    first: int                 # sample index of the first sample
    states: np.ndarray         # (N, n_state) true state after each sample period
    angles: np.ndarray         # (N,) shaft angle, rad, from the start of revolution ``rev0``
    rev0: int                  # whole revolutions before this block's angle origin
    omega0: float              # rad/s at the block start and end
    omega1: float
    steady: bool               # not ramping (speed nor fits)
    epoch: int                 # changes whenever the dynamics changed (Poincare restart)
    block: int                 # samples per published message (states holds whole blocks)
    # the state's coordinates in ``states``' columns; None: the whole state. The engine's
    # chunks hold :meth:`RotorModel.probe_rows` only (probe x, y, vx, vy: see probe_xy)
    columns: tuple | None = None
    changes: dict = field(default_factory=dict)   # changes for the measuring side
    diverged: str | None = None
    events: list = field(default_factory=list)    # scenario actions at this chunk's start:
                                                  # (boundary sample index, Action, extra)


def probe_xy(blk: RawBlock, rotor, station: str) -> np.ndarray:
    """(N, 2) the probe's (x, y) of a chunk's samples (a view)."""
    return rotor.probe(blk.states, station) if blk.columns is None else blk.states[:, :2]


def probe_velocity(blk: RawBlock, rows: np.ndarray, rotor, station: str) -> np.ndarray:
    """(N, 2) the probe's velocity of rows of a chunk's ``states``."""
    return rotor.probe_velocity(rows, station) if blk.columns is None else rows[:, 2:4]


class Integrator:
    """The rotor integrated chunk by chunk. :meth:`apply` is thread-safe; the rest runs on
    one thread (the integrate thread, or the caller's when headless).

    ``outputs``: 'state' (every chunk holds each sample's whole state) or 'probe' (only the
    probe's position and velocity, :meth:`RotorModel.probe_rows`: the flexible rotor's
    exponential integrator then skips the modal-to-physical transform of the rest; what the
    engine and the headless analysis need)."""

    def __init__(self, config, base_model, rotor, log, station: str | None = None,
                 scenario=None, outputs: str = 'state'):
        """``config``: the validated :class:`.settings.Config` (or a dict of validated
        parameter values, configured here)."""
        c = self.config = S.config_of(config, base_model)
        self.rotor = rotor
        self.log = log
        self.fs = c.sample_rate
        self.station = rotor.station(station)
        if outputs not in ('state', 'probe'):
            raise ValueError(f"outputs={outputs!r}: allowed 'state', 'probe'")
        self.columns = None if outputs == 'state' else tuple(rotor.probe_rows(self.station))
        self._changes = queue.Queue()
        self.lock = threading.Lock()            # guards what snapshot() reads
        self.worker = StiffnessWorker(rotor, base_model, 1.0 / self.fs)
        self.base_model = base_model
        self.applied = {k: c[k] for k in RAMPED}     # what the current system was built with
        self.omega = self.omega_target = c.op.speed
        self.accel = c.acceleration
        self.history = rotor.new_history()      # the multistep integrator's, None for RK4
        first = self.worker.build(BuildRequest(c, self.omega, True, None))
        if first.error:
            raise ValueError(first.error)
        # the step rule's last part: a sample period the rotor can integrate (engine.point)
        check_substeps(rotor, Prepared(first.system, first.rest, first.natural_hz,
                                       first.substeps), 1.0 / self.fs)
        self.info = {}
        self._swap(first)
        self.y = rotor.start_state(first.system, c.start, first.rest)
        # the vibrometer's zero: the probe's position with the rotor at rest
        self.reference = rotor.probe(first.rest[None, :], self.station)[0].copy()
        self.phase = 0.0
        self.rev = 0
        self.next_index = 1
        self.block = c.block
        self.epoch = 0
        self.divergences = 0
        self.last_divergence = ''
        self.build_error = ''
        self._requested_speed = self._full_speed = self.omega
        self._ramp_blocked_until = 0
        self._failed = None
        # scenario timeline and bearing defects (spindle_sim.engine.scenario)
        self.player = None
        if scenario is not None:
            from .scenario import ScenarioPlayer
            self.player = ScenarioPlayer(scenario, self.fs, self.block)
        self.defects = {}                       # defect id -> core.bearing_faults.DefectForce
        self._kin = None

    # -- thread-safe ---------------------------------------------------------------------
    def apply(self, changes: dict) -> None:
        """Queue validated parameter changes; applied at the next block boundary."""
        self._changes.put(dict(changes))

    def perturb(self, state) -> None:
        """Testing hook: replace the state at the next block boundary (e.g. NaN)."""
        self._changes.put({'_state': np.array(state, dtype=float)})

    @property
    def speed_rpm(self) -> float:
        return self.omega / RPM

    @property
    def model(self):
        """The SpindleModel of the current configuration (unbalance, preload, temperatures)."""
        return self.config.model

    @property
    def values(self) -> dict:
        """The current parameters as set (a copy; ROS names, edge units)."""
        return dict(self.config.values)

    @property
    def ramping(self) -> bool:
        return self.omega != self.omega_target or (self.applied != self._targets() and
                                                   self._failed != self._targets())

    # -- the integrate thread --------------------------------------------------------------
    def _targets(self) -> dict:
        return {k: self.config[k] for k in RAMPED}

    def _swap(self, built: Built) -> None:
        """Use a finished build at this block boundary (the latest unbalance wins)."""
        self.system = self.rotor.with_unbalance(built.system, self.model.unbalance)
        self.substeps = built.substeps
        self.rest = built.rest
        self.applied = {k: built.request.config[k] for k in RAMPED}
        self.built_op = built.request.config.op      # its fits in SI (speed: the target's)
        with self.lock:
            self.info = dict(natural_hz=built.natural_hz, supports=built.supports,
                             substeps=built.substeps, system_rpm=built.request.speed / RPM,
                             build_s=built.seconds)

    def _take_changes(self) -> dict:
        """Apply queued changes to the targets; return those for the measuring side."""
        fwd = {}
        while True:
            try:
                ch = self._changes.get_nowait()
            except queue.Empty:
                return fwd
            groups = set()
            if '_state' in ch:
                self.y[:] = ch.pop('_state')
            for k, val in ch.items():
                group = S.SPEC[k].group
                groups.add(group)
                if group in ('vibrometer', 'spectrum', 'pacing', 'diagnostics'):
                    fwd[k] = val
            if ch:
                self.config = c = self.config.changed(ch, self.base_model)
            if 'speed' in groups:
                self.omega_target = c.op.speed
                self.accel = c.acceleration
            if groups & {'dynamics', 'unbalance'}:
                self.epoch += 1
                self._kin = None
            if 'unbalance' in groups:
                self.system = self.rotor.with_unbalance(self.system, self.model.unbalance)
            if 'block' in groups:
                self.block = c.block

    def _next_values(self) -> dict:
        """The ramped parameters one step from the applied ones toward the targets."""
        target = self._targets()
        steps = max(math.ceil(abs(target[k] - self.applied[k]) / RAMP_STEP[k] - 1e-9)
                    for k in RAMPED)
        if steps <= 1:
            return target
        return {k: self.applied[k] + (target[k] - self.applied[k]) / steps for k in RAMPED}

    def _handle(self, built: Built | None) -> None:
        if built is None:
            return
        if built.error:
            with self.lock:
                self.build_error = built.error
            self.log.error(f'stiffness retune failed, keeping the previous system: '
                           f'{built.error}')
            # the fit steps toward these targets stop (the last good system stays); a new
            # change of them retries; retunes for speed go on with the fits applied so far
            if built.request.config.values != dict(self.config.values, **self.applied):
                self._failed = self._targets()
            else:
                self._full_speed = built.request.speed     # not this exact build again
            return
        self._swap(built)
        with self.lock:
            self.build_error = ''
        self.epoch += 1

    def _request(self, samples: int) -> BuildRequest | None:
        """What to build next, if anything (during a speed ramp: for the speed at the end of
        the next ``samples``)."""
        fits = (self.applied != self._targets() and self._failed != self._targets() and
                self.next_index >= self._ramp_blocked_until)
        step = self._next_values() if fits else self.applied
        config = (self.config if step == self._targets() else
                  self.config.changed(step, self.base_model))
        if fits:
            self._ramp_blocked_until = self.next_index + self.block   # one step per block
        if self.omega != self.omega_target:
            ahead = self.omega + math.copysign(self.accel, self.omega_target - self.omega) * (
                samples / self.fs)
            lo, hi = sorted((self.omega, self.omega_target))
            ahead = min(max(ahead, lo), hi)
            if fits or abs(ahead - self._requested_speed) >= RETUNE_RPM * RPM:
                self._requested_speed = ahead
                return BuildRequest(config, ahead, False, self.rest)
            return None
        if fits or self._full_speed != self.omega:
            # intermediate steps of a ramp reuse the rest state and the inner-ring table; the
            # last one is exact, with its own equilibrium
            last = all(config[k] == self.config[k] for k in RAMPED)
            self._requested_speed = self.omega
            if last:
                self._full_speed = self.omega
            return BuildRequest(config, self.omega, last, self.rest)
        return None

    def _retune(self, samples: int, sync: bool) -> None:
        if sync:
            if not self.worker.idle:
                self._handle(self.worker.wait())
            self._handle(self.worker.take())
            req = self._request(samples)
            if req is not None:
                self._handle(self.worker.build(req))
            return
        built, idle = self.worker.poll()
        self._handle(built)
        if idle:
            req = self._request(samples)
            if req is not None:
                self.worker.submit(req)

    def chunk(self, blocks: int, sync: bool, most: int | None = None) -> RawBlock:
        """Take changes, retune, integrate ``blocks`` blocks (at most ``most`` samples: a run's
        last chunk); the chunk's raw samples."""
        events = self._scenario() if self.player is not None else []
        if self.player is not None:
            lim = self.player.samples_to_next(self.next_index)
            if lim is not None:
                most = lim if most is None else min(most, lim)
        fwd = self._take_changes()
        n = blocks * self.block if most is None else min(blocks * self.block, most)
        self._retune(n, sync)
        steady = not self.ramping
        blk = self._integrate(n, steady)
        blk.changes = fwd
        blk.events = events
        return blk

    # -- scenario and defects ----------------------------------------------------------------
    def kinematics(self, side: str, speed: float):
        """Bearing kinematics of ``side`` at ``speed`` for the current model and fit."""
        if self._kin is None:
            from ..core.bearing_faults import KinematicsCache
            self._kin = KinematicsCache(self.model, self.config.op.interference)
        return self._kin(side, speed)

    def _scenario(self) -> list:
        """Take the scenario's actions due at this boundary: parameter changes queued (as a
        parameter change would be), defects switched on or off; [(boundary, action, extra)]."""
        from ..core.bearing_faults import DefectForce
        out = []
        for boundary, a in self.player.take(self.next_index):
            extra = []
            if a.changes:
                self._changes.put(dict(a.changes))
            if a.defect is not None:
                side = a.defect.side
                self.defects[a.defect_id] = DefectForce(
                    a.defect, lambda w, side=side: self.kinematics(side, w))
                k = self.kinematics(side, max(self.omega, self.omega_target))
                extra = [(f'{key}_hz', k.frequencies[key])
                         for key in ('BPFO', 'BPFI', 'BSF', 'FTF')]
                extra.append(('at_speed_rpm', max(self.omega, self.omega_target) / RPM))
            elif a.kind == 'defect_end':
                self.defects.pop(a.defect_id, None)
            out.append((boundary, a, extra))
        return out

    def _defect_force(self, angles, alpha: float):
        """(n, 4) force pair of the active defects for the samples of a segment, or None."""
        if not self.defects:
            return None
        n = angles.size
        t = np.arange(1, n + 1) / self.fs
        shaft = angles + 2 * math.pi * self.rev
        speed = self.omega + alpha * t
        force = np.zeros((n, 4))
        for gen in self.defects.values():
            c = 0 if gen.defect.side == 'left' else 2
            force[:, c:c + 2] += gen.force(shaft, speed)
        return force

    def _integrate(self, n: int, steady: bool) -> RawBlock:
        states = np.empty((n, self.rotor.n_state if self.columns is None
                           else len(self.columns)))
        angles = np.empty(n)
        omega0 = self.omega
        rev0 = self.rev
        diverged = None
        done = 0
        while done < n:
            k = n - done
            alpha, landing = 0.0, False
            if self.omega != self.omega_target:
                dw = self.omega_target - self.omega
                k_ramp = max(1, int(round(abs(dw) / self.accel * self.fs)))
                if k_ramp <= k:             # the ramp ends in this block: land exactly
                    k, alpha, landing = k_ramp, dw / (k_ramp / self.fs), True
                else:
                    alpha = math.copysign(self.accel, dw)
            msg = self._segment(states[done:done + k], angles[done:done + k], alpha,
                                self.next_index + done)
            diverged = diverged or msg
            T = k / self.fs
            self.phase += self.omega * T + 0.5 * alpha * T * T
            self.omega = self.omega_target if landing else self.omega + alpha * T
            done += k
        turns = math.floor(self.phase / (2 * math.pi))
        self.phase -= turns * 2 * math.pi
        self.rev += turns
        self.next_index += n
        return RawBlock(self.next_index - n, states, angles, rev0, omega0, self.omega, steady,
                        self.epoch, self.block, columns=self.columns, diverged=diverged)

    def _segment(self, out, angles, alpha: float, first: int) -> str | None:
        """Integrate len(out) samples (the first is sample ``first``) from the current state;
        on divergence reset to the static equilibrium and carry on (once per segment; then
        hold the equilibrium)."""
        n = out.shape[0]
        sub = self.substeps
        dt = 1.0 / (self.fs * sub)
        t = np.arange(1, n + 1) / self.fs
        angles[:] = self.phase + self.omega * t + 0.5 * alpha * t * t
        rotor = self.rotor
        force = self._defect_force(angles, alpha)
        # (the kernels take the shaft's angle: the model puts the unbalance phu ahead of it)
        status, steps = rotor.integrate(self.y, dt, n * sub, self.phase, self.omega,
                                        alpha, self.system, out, sub, self.history,
                                        force=force, rows=self.columns)
        if status == 0:
            return None
        good = rotor.good_rows(steps, sub)
        err = rotor.diverged(status, (first - 1 + good) / self.fs, self.y)
        with self.lock:
            self.divergences += 1
            self.last_divergence = str(err)
        self.log.error(f'{err}; reset to the static equilibrium, simulation goes on')
        self.y[:] = self.rest
        self.epoch += 1
        rest = out[good:]
        if rest.shape[0]:
            t0 = good / self.fs
            ph = self.phase + self.omega * t0 + 0.5 * alpha * t0 * t0
            status, _ = rotor.integrate(self.y, dt, rest.shape[0] * sub, ph,
                                        self.omega + alpha * t0, alpha, self.system, rest, sub,
                                        self.history,
                                        force=None if force is None else force[good:],
                                        rows=self.columns)
            if status != 0:
                self.y[:] = self.rest
                rest[:] = self.y if self.columns is None else self.y[list(self.columns)]
        return str(err)


__all__ = ['Integrator', 'RawBlock', 'probe_xy', 'probe_velocity', 'RAMP_STEP', 'RAMPED',
           'RETUNE_RPM', 'CHUNK_BLOCKS', 'os_thread_name']
