"""Builds rotor systems for new operating points off the real-time path.

A retune (new speed during a ramp, new fits) needs the fit models solved and the system packed:
milliseconds of Python that must not stall the integrator. The worker thread works on the
latest request only; the integrator swaps the result in at a block boundary. ``build`` is also
called directly (synchronously) for the first system and when running as fast as possible.
"""

from __future__ import annotations

import collections
import threading
import time
from dataclasses import dataclass, replace

import numpy as np

from ..core.interference import inner_ring_stiffness_table
from ..core.params import RPM
from ..core.stiffness import SIDES
from . import settings as S
from .point import MAX_SUBSTEPS, prepare_point

SPEED_GRID_RPM = np.arange(0.0, 24000.0 + 1.0, 500.0)   # inner-ring table for ramps, rpm


@dataclass(frozen=True)
class BuildRequest:
    config: S.Config           # the settings to build with (SI, frozen)
    speed: float               # rad/s
    full: bool                 # exact fit models and a new equilibrium (else: ramp build)
    rest: np.ndarray | None    # equilibrium to reuse for a ramp build


@dataclass(frozen=True)
class Built:
    request: BuildRequest
    system: object = None
    rest: np.ndarray | None = None
    natural_hz: np.ndarray | None = None
    substeps: int = 1
    supports: dict | None = None
    error: str | None = None
    seconds: float = 0.0


class StiffnessWorker(threading.Thread):
    """Builds systems in the background; only the latest request is worked on."""

    def __init__(self, rotor, base_model, sample_period: float):
        super().__init__(name='spindle_sim.stiffness', daemon=True)
        self.rotor = rotor
        self.base_model = base_model
        self.sample_period = sample_period
        self._cv = threading.Condition()
        self._request = None
        self._result = None
        self._busy = False
        self._stopping = False
        self._tables = collections.OrderedDict()

    def submit(self, request: BuildRequest) -> None:
        with self._cv:
            self._request = request
            self._cv.notify_all()

    def take(self) -> Built | None:
        with self._cv:
            r, self._result = self._result, None
            return r

    def poll(self) -> tuple:
        """(finished build or None, idle) in one look: a build that finishes between a take
        and an idle check would otherwise be asked for again."""
        with self._cv:
            r, self._result = self._result, None
            return r, not self._busy and self._request is None

    def wait(self, timeout: float | None = None) -> Built | None:
        """Wait until the pending request is built (or none is pending); take the result."""
        with self._cv:
            self._cv.wait_for(lambda: self._stopping or (not self._busy and self._request is None),
                              timeout)
            r, self._result = self._result, None
            return r

    @property
    def idle(self) -> bool:
        with self._cv:
            return not self._busy and self._request is None

    def stop(self) -> None:
        with self._cv:
            self._stopping = True
            self._cv.notify_all()

    def run(self) -> None:
        from .integrator import os_thread_name
        os_thread_name('spindle.retune')
        while True:
            with self._cv:
                while self._request is None and not self._stopping:
                    self._cv.wait()
                if self._stopping:
                    return
                req, self._request = self._request, None
                self._busy = True
            built = self.build(req)
            with self._cv:
                self._result = built
                self._busy = False
                self._cv.notify_all()

    def _inner(self, model, interference: float):
        """k_r(side, speed) of one bearing, interpolated over SPEED_GRID_RPM (cached)."""
        key = (interference, model.preload, model.temperatures)
        tab = self._tables.get(key)
        if tab is None:
            tab = {s: inner_ring_stiffness_table(model, s, [interference],
                                                 SPEED_GRID_RPM * RPM)[:, 0] for s in SIDES}
            self._tables[key] = tab
            while len(self._tables) > 8:
                self._tables.popitem(last=False)
        return lambda side, w: float(np.interp(w, SPEED_GRID_RPM * RPM, tab[side]))

    def build(self, req: BuildRequest) -> Built:
        t0 = time.perf_counter()
        try:
            model = req.config.model
            op = replace(req.config.op, speed=req.speed)
            inner = None if req.full else self._inner(model, op.interference)
            # the one way to make a point ready (engine.point): the integrator's own
            # preparation about the rest too (the flexible rotor's modal transform at this
            # speed and fit; for an exact build also its internal step: the steps of a ramp
            # run at 10 us), off the real-time path
            p = prepare_point(self.rotor, model, op, self.sample_period, inner, req.rest,
                              req.full)
            return Built(req, p.system, p.rest, p.natural_hz, p.substeps,
                         self.rotor.supports(p.system), seconds=time.perf_counter() - t0)
        except Exception as e:          # noqa: BLE001 - reported on /diagnostics; old system stays
            return Built(req, error=f'{type(e).__name__}: {e}', seconds=time.perf_counter() - t0)


__all__ = ['StiffnessWorker', 'BuildRequest', 'Built', 'MAX_SUBSTEPS']
