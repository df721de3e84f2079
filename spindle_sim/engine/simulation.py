"""The simulation engine: integrate, measure, pace and emit messages to a sink. No rclpy.

The ROS node and the headless recorder drive the same :class:`Simulation`; only the sink
differs (:mod:`spindle_sim.ros.node` publishes, :class:`.sinks.McapSink` writes a file).

Threads, when started with :meth:`Simulation.start` (the node):

``integrate``  RK4 chunks (compiled, GIL released), ramps, changes and retunes at block
               boundaries (:class:`.integrator.Integrator`).
``publish``    the vibrometer model and decimation (:class:`.measurement.Measurement`), pacing
               to the wall clock, messages to the sink: the decimated samples every 2 ms
               (``PACE_SLOT_S``: evenly paced, each at most a slot after it is due, not ten
               at once per block), each block when its last sample is due.
``stiffness``  the retune worker (:mod:`.worker`).

:meth:`Simulation.run` does the same in the caller's thread, as fast as possible (headless).
At ``real_time_factor`` 0 both integrate the same chunks with retunes built in line, so the
same settings and seed give the same samples bit for bit.
"""

from __future__ import annotations

import math
import queue
import sys
import threading
import time

import numpy as np

from ..core.rotor import DEFAULT_ROTOR, rotor_model
from ..io.cdr import Vector3StampedPacker
from . import messages as M
from .diagnostics import DiagnosticsReporter
from .integrator import Integrator
from .measurement import Measurement

CHUNK_BLOCKS = 8               # blocks integrated and measured together at real_time_factor 0
CHUNK_BLOCKS_PACED = 4         # ... and when paced (parameter changes: <= 3 chunks later)
SWITCH_INTERVAL_S = 0.0005     # sys.setswitchinterval while the engine runs
QUEUE_CHUNKS = 2               # integrated chunks waiting for the publisher at most
WAIT_SLICE_S = 0.05            # pacing waits in slices, so a new real_time_factor acts at once
PACE_SLOT_S = 0.002            # decimated samples go out in slots of this much simulated time


class Simulation:
    """The spindle simulated block by block, seen through the vibrometer, emitted to ``sink``.

    ``sink.write(key, data, log_ns)`` takes each message (``key`` from
    :data:`spindle_sim.interface.TOPICS`, ``data`` exact CDR bytes, ``log_ns`` its simulated
    publish time) and ``sink.ok()`` says whether it can still take messages. Thread-safe:
    :meth:`apply`, :meth:`snapshot`, :meth:`stop`, :attr:`speed_rpm`.
    """

    def __init__(self, values: dict, model, sink, log, rotor=None, station: str | None = None,
                 scenario=None):
        """``scenario``: a validated :class:`.scenario.Scenario` to play (its ``parameters``
        already in ``values``); its actions go out on ``events`` (ground truth)."""
        self.sink = sink
        self.scenario = scenario
        self.log = log
        self.rotor = rotor or rotor_model(values.get('rotor_model', DEFAULT_ROTOR), model)
        self.fs = float(values['sample_rate_hz'])
        self.clock = M.SampleClock(self.fs)
        self.integ = Integrator(values, model, self.rotor, log,
                                station or values.get('probe_station') or None, scenario)
        self.reference = self.integ.reference
        chunk = CHUNK_BLOCKS * int(self.fs / 10.0)      # blocks are at most fs / 10 samples
        self.meas = Measurement(values, self.rotor, self.integ.station, self.reference, chunk)
        frame = values['frame_id']
        self.cloud = M.CloudPacker(frame, self.fs)
        self.v3 = Vector3StampedPacker(frame).pack
        self.reporter = DiagnosticsReporter()
        self._stop = threading.Event()
        self._rtf_changed = threading.Event()
        self._chunks = queue.Queue(maxsize=QUEUE_CHUNKS)
        self._lock = threading.Lock()
        self._threads = []
        self._rtf = float(values['real_time_factor'])
        self._anchor = None                     # (wall monotonic s, sim s) of the pacing
        self._next_spectrum = 0
        self._steady = True
        self.sink_error = None                  # what stopped the sink, if anything
        self._paced = 0                         # the last sample index paced for
        self.stats = dict(blocks=0, samples=0, overruns=0, resyncs=0, published_index=0,
                          clipped=0, max_lateness=0.0, spectra=0, decimated=0)
        self._warm_up()

    # -- thread-safe API -------------------------------------------------------------------
    def start(self) -> None:
        # The integrate thread gives the GIL up during each RK4 call and must get it back at
        # once: with the default 5 ms switch interval a busy publish thread keeps it that long.
        sys.setswitchinterval(min(sys.getswitchinterval(), SWITCH_INTERVAL_S))
        self.integ.worker.start()
        for name, target in (('integrate', self._integrate_loop),
                             ('publish', self._publish_loop)):
            t = threading.Thread(target=self._guard(target), name=f'spindle_sim.{name}',
                                 daemon=True)
            t.start()
            self._threads.append(t)

    def stop(self, timeout: float = 1.0) -> None:
        self._stop.set()
        self.integ.worker.stop()
        deadline = time.monotonic() + timeout
        for t in self._threads:
            t.join(max(0.0, deadline - time.monotonic()))

    def interrupt(self) -> None:
        """End :meth:`run` after the chunk in hand (signal-safe: sets a flag)."""
        self._stop.set()

    def apply(self, changes: dict) -> None:
        """Validated parameter changes: at the next block boundary (the pacing at once)."""
        if 'real_time_factor' in changes:
            self._rtf = float(changes['real_time_factor'])
            self._rtf_changed.set()
        self.integ.apply(changes)

    def perturb(self, state) -> None:
        self.integ.perturb(state)

    @property
    def speed_rpm(self) -> float:
        return self.integ.speed_rpm

    @property
    def as_fast_as_possible(self) -> bool:
        """real_time_factor 0: nothing is late, so a recorder may make the engine wait."""
        return self._rtf <= 0

    @property
    def running(self) -> bool:
        return any(t.is_alive() for t in self._threads)

    @property
    def alive(self) -> bool:
        """Every engine thread started and still running (one that failed is not)."""
        return bool(self._threads) and all(t.is_alive() for t in self._threads)

    def snapshot(self) -> dict:
        """Everything /diagnostics reports, from the latest published samples."""
        integ = self.integ
        with self._lock:
            s = dict(self.stats)
            s['anchor'] = self._anchor
            steady = self._steady
        with integ.lock:
            s.update(info=dict(integ.info), divergences=integ.divergences,
                     last_divergence=integ.last_divergence, build_error=integ.build_error)
        s.update(speed_rpm=integ.speed_rpm, target_rpm=integ.omega_target * 30 / math.pi,
                 steady=steady, rotor_model=self.rotor.name, station=integ.station)
        s.update(self.meas.snapshot(s['published_index'], s['speed_rpm'], steady))
        return s

    def report(self, wall: float | None = None, problems=(), extra=()):
        """(level, message, values) of /diagnostics now (``wall``: monotonic time, for the
        real-time factor since the last report)."""
        player = self.integ.player
        if player is not None:
            extra = list(extra) + player.status() + [
                ('bearing_defects', ', '.join(
                    f'{g.defect.location}@{"front" if g.defect.side == "left" else "rear"}'
                    for g in list(self.integ.defects.values())) or 'none')]
        return self.reporter.report(self.snapshot(), dict(self.integ.values),
                                    self.reference, self.fs, wall, problems, extra)

    def diagnostics_message(self, level, message, values) -> tuple:
        """(stamp ns, CDR bytes) of a /diagnostics message at the last published sample."""
        from ..interface import NODE_NAME
        stamp = self.clock.ns(self.stats['published_index'])
        return stamp, M.diagnostics(stamp, f'{NODE_NAME}: spindle', NODE_NAME, level, message,
                                    values)

    # -- as fast as possible, in the caller's thread (headless) ----------------------------
    def run(self, samples: int, diagnostics_every: int | None = None, progress=None) -> dict:
        """Integrate and emit ``samples`` samples now; a /diagnostics message every
        ``diagnostics_every`` samples (and one at the end if none was due). Returns stats."""
        done = 0
        next_diag = diagnostics_every or 0
        diags = 0
        while done < samples and not self._stop.is_set():
            blk = self.integ.chunk(CHUNK_BLOCKS, sync=True, most=samples - done)
            n = blk.states.shape[0]
            self._measured(blk)
            self._emit(blk, paced=False)
            done += n
            last = self.stats['published_index']
            if diagnostics_every and (last >= next_diag or (done >= samples and not diags)):
                while next_diag <= last:
                    next_diag += diagnostics_every
                stamp, data = self.diagnostics_message(*self.report())
                self.sink.write('diagnostics', data, stamp)
                diags += 1
            if progress:
                progress(done / samples)
        if self.sink_error is not None:
            raise OSError(f'stopped after {done} of {samples} samples: {self.sink_error}')
        return dict(self.stats)

    # -- threads -----------------------------------------------------------------------------
    def _warm_up(self) -> None:
        """Compile (or load from numba's cache) the integrator now, not in the first block."""
        if self.rotor.integrator_cached() is False:
            self.log.info('compiling the integrator, first start only (~30 s; make setup or '
                          'python -m spindle_sim.warmup does it ahead)')
        t0 = time.perf_counter()
        self.rotor.integrate(self.integ.y.copy(), 1.0 / self.fs, 0, 0.0, self.integ.omega, 0.0,
                             self.integ.system, np.empty((0, self.rotor.n_state)), 1)
        if time.perf_counter() - t0 > 1.0:
            self.log.info(f'compiled the integrator in {time.perf_counter() - t0:.1f} s '
                          '(numba caches it for the next start)')

    def _guard(self, target):
        def run():
            try:
                target()
            except Exception as e:      # a thread that dies must say why
                if not self._stop.is_set():
                    self.log.error(f'{threading.current_thread().name} failed: '
                                   f'{type(e).__name__}: {e}')
                    raise
        return run

    def _integrate_loop(self) -> None:
        integ = self.integ
        while not self._stop.is_set():
            paced = integ.values['real_time_factor'] > 0
            blocks = CHUNK_BLOCKS_PACED if paced else CHUNK_BLOCKS
            blk = integ.chunk(blocks, sync=not paced)
            while not self._stop.is_set():
                try:
                    self._chunks.put(blk, timeout=0.1)
                    break
                except queue.Full:
                    continue

    def _publish_loop(self) -> None:
        while not self._stop.is_set():
            try:
                blk = self._chunks.get(timeout=0.1)
            except queue.Empty:
                continue
            self._measured(blk)
            if not self._emit(blk, paced=True):
                return

    def _measured(self, blk) -> None:
        if blk.changes:
            self.meas.apply(blk.changes)
        self.meas.measure(blk)
        with self._lock:
            self._steady = blk.steady

    def _emit(self, blk, paced: bool) -> bool:
        """Messages of a measured chunk, block by block; False when stopping."""
        n = blk.states.shape[0]
        size = blk.block
        meas, dec_k, dec, ready = blk.meas, blk.dec_k, blk.dec, blk.ready
        write, ns = self.sink.write, self.clock.ns
        d = 0
        slot = max(1, int(round(self.fs * PACE_SLOT_S)))
        for j0 in range(0, n, size):
            first = blk.first + j0
            last = first + min(size, n - j0) - 1
            try:
                lateness = None
                # the decimated samples whose completing sample falls in one pacing slot, when
                # the slot's last of them is due; the block's own slot waits for the block
                while d < dec_k.size and ready[d] <= last:
                    end = min(last, (int(ready[d]) - 1) // slot * slot + slot)
                    e = d
                    while e < dec_k.size and ready[e] <= end:
                        e += 1
                    if paced:
                        if end == last:
                            lateness = self._pace(last, first, count=True)
                        elif self._pace(int(ready[e - 1]), first, count=False) is None:
                            return False
                        if end == last and lateness is None:
                            return False
                    for k in range(d, e):
                        t = ns(int(dec_k[k]))
                        write('decimated', self.v3(t, float(dec[0, k]), float(dec[1, k])), t)
                    d = e
                if lateness is None:
                    lateness = self._pace(last, first, count=True) if paced else 0.0
                if lateness is None:
                    return False
                if j0 == 0 and blk.events:
                    self._write_events(blk.events)
                stamp, t_last = ns(first), ns(last)
                write('displacement', self.cloud.pack(stamp, meas[:, j0:j0 + size]), t_last)
                write('clock', M.clock(t_last), t_last)
                if last >= self._next_spectrum and last >= self.meas.values['spectrum_size']:
                    spec = self.meas.spectrum(last)
                    if spec is not None:
                        write('spectrum', M.spectrum(*spec), t_last)
                        with self._lock:
                            self.stats['spectra'] += 1
                    self._next_spectrum = last + max(1, int(round(
                        self.fs / self.meas.values['spectrum_rate_hz'])))
            except Exception as exc:
                if self._stop.is_set() or not self.sink.ok():
                    self.sink_error = exc
                    self._stop.set()
                    return False
                raise
            with self._lock:
                st = self.stats
                st['blocks'] += 1
                st['samples'] += last - first + 1
                st['published_index'] = last
                st['clipped'] = self.meas.clipped
                st['max_lateness'] = max(st['max_lateness'], lateness)
        with self._lock:
            self.stats['decimated'] += int(dec_k.size)
        return True

    def _write_events(self, events) -> None:
        """Each scenario action that took effect at this chunk's start, stamped with its
        boundary's time, on ``events`` (a DiagnosticArray: name, step text, values)."""
        from ..interface import NODE_NAME
        from .scenario import event_values
        for boundary, action, extra in events:
            t = self.clock.ns(boundary)
            vals = event_values(self.scenario, action, boundary, self.fs) + list(extra)
            self.sink.write('events', M.diagnostics(
                t, f'{NODE_NAME}: scenario {self.scenario.name}', NODE_NAME, M.OK,
                f'step {action.step + 1}/{self.scenario.n_steps} {action.kind}: {action.text}',
                vals), t)
            with self._lock:
                self.stats['events'] = self.stats.get('events', 0) + 1

    def _pace(self, index: int, first: int, count: bool) -> float | None:
        """Wait until sample ``index`` is due; its lateness (s), or None when stopping.
        ``count``: a block's last sample (late by more than a block is an overrun)."""
        while True:
            rtf = self._rtf
            if rtf <= 0:
                self._anchor = None
                return 0.0
            if self._anchor is None or self._rtf_changed.is_set():
                self._rtf_changed.clear()
                self._anchor = (time.monotonic(), max(first - 1, self._paced) / self.fs)
            t = index / self.fs
            deadline = self._anchor[0] + (t - self._anchor[1]) / rtf
            wait = deadline - time.monotonic()
            if wait <= 0:
                break
            # a plain sleep (cheaper than an Event wait, ~1000 a second), stop checked after
            time.sleep(min(wait, WAIT_SLICE_S))
            if self._stop.is_set():
                return None
        lateness = time.monotonic() - deadline
        self._paced = index
        if count:
            period = self.integ.block / self.fs / rtf
            if lateness > period:                       # not out before the next was due
                with self._lock:
                    self.stats['overruns'] += 1
                if lateness > max(0.5, 20 * period):    # far behind: start a new schedule
                    self._anchor = (time.monotonic(), t)
                    with self._lock:
                        self.stats['resyncs'] += 1
        return lateness


__all__ = ['Simulation', 'CHUNK_BLOCKS', 'CHUNK_BLOCKS_PACED']
