"""The simulation engine: integrate, measure, pace and emit messages to a sink. No rclpy.

The ROS node and the headless recorder drive the same :class:`Simulation`; only the sink
differs (:mod:`spindle_sim.ros.node` publishes, :class:`.sinks.McapSink` writes a file).

Threads, when started with :meth:`Simulation.start` (the node):

``integrate``  RK4 chunks (compiled, GIL released), ramps, changes and retunes at block
               boundaries (:class:`.integrator.Integrator`).
``publish``    the vibrometer model and decimation (:class:`.measurement.Measurement`), pacing
               to the wall clock, messages to the sink: each block when its last sample is
               due.
``decimated``  the decimated samples, each when due, on a schedule of its own: a stall of
               the publish thread (a block's work, a slow subscriber) never bursts them, and
               after a stall of its own it catches up at ``DEC_CATCHUP`` times the rate.
``stiffness``  the retune worker (:mod:`.worker`).

:meth:`Simulation.run` does the same in the caller's thread, as fast as possible (headless).
At ``real_time_factor`` 0 both integrate the same chunks with retunes built in line, so the
same settings and seed give the same samples bit for bit.
"""

from __future__ import annotations

import collections
import math
import queue
import sys
import threading
import time

import numpy as np

from ..core.rotor import rotor_model
from ..interface import STATE_JOINTS
from ..io.cdr import Vector3StampedPacker
from . import messages as M
from . import settings as S
from .diagnostics import DiagnosticsReporter
from .integrator import CHUNK_BLOCKS, Integrator, os_thread_name
from .measurement import Measurement

CHUNK_BLOCKS_PACED = 4         # ... and when paced (parameter changes: <= 3 chunks later; 8
                               # saved 2 points of CPU but starved a subscriber beside a CPU
                               # hog: docs/benchmarks.md)
SWITCH_INTERVAL_S = 0.0005     # sys.setswitchinterval while the engine runs
QUEUE_CHUNKS = 2               # integrated chunks waiting for the publisher at most
WAIT_SLICE_S = 0.05            # pacing waits in slices, so a new real_time_factor acts at once
DEC_PAUSE_S = 0.001            # the sampled streams go out once per this much wall time ...
DEC_CATCHUP = 3.0              # ... each at most this many times its rate's share (catch-up)
DEC_QUEUE_S = 5.0              # decimated samples waiting to be sent, paced, at most (seconds)
DEC_QUEUE_MIN = 4096           # ... and as fast as possible (samples)
DRAIN_WAIT_S = 0.5             # at the stop, how long the decimated thread waits for the last
                               # published block before it sends what is queued up to it


class Simulation:
    """The spindle simulated block by block, seen through the vibrometer, emitted to ``sink``.

    ``sink.write(key, data, log_ns)`` takes each message (``key`` from
    :data:`spindle_sim.interface.TOPICS`, ``data`` exact CDR bytes, ``log_ns`` its simulated
    publish time) and ``sink.ok()`` says whether it can still take messages. Thread-safe:
    :meth:`apply`, :meth:`snapshot`, :meth:`stop`, :attr:`speed_rpm`.
    """

    def __init__(self, config, model, sink, log, rotor=None, station: str | None = None,
                 scenario=None):
        """``config``: the validated :class:`.settings.Config` (or a dict of validated
        parameter values, configured here); ``scenario``: a validated
        :class:`.scenario.Scenario` to play (its ``parameters`` already in ``config``); its
        actions go out on ``events`` (ground truth)."""
        config = S.config_of(config, model)
        self.sink = sink
        self.scenario = scenario
        self.log = log
        self.rotor = rotor or rotor_model(config.rotor_model, model, config.integrator)
        self.fs = config.sample_rate
        self.clock = M.SampleClock(self.fs)
        # the chunks hold the probe's rows only (all that is measured and published)
        self.integ = Integrator(config, model, self.rotor, log,
                                station or config.probe_station, scenario, outputs='probe')
        self.reference = self.integ.reference
        chunk = CHUNK_BLOCKS * int(self.fs / 10.0)      # blocks are at most fs / 10 samples
        self.meas = Measurement(dict(config.values), self.rotor, self.integ.station,
                                self.reference, chunk)
        frame = config['frame_id']
        self.cloud = M.CloudPacker(frame, self.fs)
        self.v3packer = Vector3StampedPacker(frame)
        self.v3 = self.v3packer.pack
        self._joints = M.JointStatePacker('', STATE_JOINTS)
        self._polygon = {k: M.PolygonPacker(frame) for k in ('spectrum_x', 'spectrum_y')}
        self.reporter = DiagnosticsReporter()
        self._stop = threading.Event()
        self._rtf_changed = threading.Event()
        self._chunks = queue.Queue(maxsize=QUEUE_CHUNKS)
        self._published_all = threading.Event()     # the publish thread has ended
        self._dec_queue = collections.deque()    # (ready index, index, x, y) to send, paced
        self._dec_cv = threading.Condition()
        self._lock = threading.Lock()
        self._threads = []
        self._rtf = config.real_time_factor
        self._anchor = None                     # (wall monotonic s, sim s) of the pacing
        self._next_spectrum = 0
        self._steady = True
        self.sink_error = None                  # what stopped the sink, if anything
        self._paced = 0                         # the last sample index paced for
        self.stats = dict(blocks=0, samples=0, overruns=0, resyncs=0, published_index=0,
                          clipped=0, max_lateness=0.0, spectra=0, decimated=0,
                          decimated_dropped=0)
        self._warm_up()

    # -- thread-safe API -------------------------------------------------------------------
    def start(self) -> None:
        # The integrate thread gives the GIL up during each RK4 call and must get it back at
        # once: with the default 5 ms switch interval a busy publish thread keeps it that long.
        sys.setswitchinterval(min(sys.getswitchinterval(), SWITCH_INTERVAL_S))
        self.integ.worker.start()
        for name, target in (('integrate', self._integrate_loop),
                             ('publish', self._publish_loop),
                             ('decimated', self._decimated_loop)):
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
        os_thread_name('spindle.integr')
        integ = self.integ
        while not self._stop.is_set():
            paced = integ.config.real_time_factor > 0
            blocks = CHUNK_BLOCKS_PACED if paced else CHUNK_BLOCKS
            blk = integ.chunk(blocks, sync=not paced)
            while not self._stop.is_set():
                try:
                    self._chunks.put(blk, timeout=0.1)
                    break
                except queue.Full:
                    continue

    def _publish_loop(self) -> None:
        os_thread_name('spindle.publish')
        try:
            while not self._stop.is_set():
                try:
                    blk = self._chunks.get(timeout=0.1)
                except queue.Empty:
                    continue
                self._measured(blk)
                if not self._emit(blk, paced=True):
                    return
        finally:
            self._published_all.set()           # the decimated thread's drain may begin

    def _measured(self, blk) -> None:
        if blk.changes:
            self.meas.apply(blk.changes)
        self.meas.measure(blk)
        with self._lock:
            self._steady = blk.steady

    def _emit(self, blk, paced: bool) -> bool:
        """Messages of a measured chunk, block by block; False when stopping. Paced, the
        decimated samples go to the decimated thread (:meth:`_decimated_loop`), which sends
        each when due on a schedule of its own; else they are written here, in order."""
        n = blk.states.shape[0]
        size = blk.block
        meas = blk.meas
        write, ns = self.sink.write, self.clock.ns
        # both sampled streams, in the order their samples are complete, packed at once:
        # (ready index, topic key, CDR bytes, log ns) per sample
        ready = np.concatenate([blk.ready, blk.wide_ready])
        order = np.argsort(ready, kind='stable')
        ready = ready[order]
        idx = np.concatenate([blk.dec_k, blk.wide_k])[order]
        data = self.v3packer.pack_many(self.clock.ns_array(idx),
                                       np.concatenate([blk.dec[0], blk.wide[0]])[order],
                                       np.concatenate([blk.dec[1], blk.wide[1]])[order])
        keys = [('decimated', 'wideband')[w] for w in (order >= blk.dec_k.size).tolist()]
        log = self.clock.ns_array(ready).tolist()
        ready = ready.tolist()
        total = len(ready)
        d = 0
        if paced and total:
            with self._dec_cv:
                # as fast as possible nothing is late: wait for the decimated thread; paced,
                # a decimated stream stalled for DEC_QUEUE_S loses its oldest (counted)
                while (self._rtf <= 0 and len(self._dec_queue) > DEC_QUEUE_MIN
                       and not self._stop.is_set()):
                    self._dec_cv.wait(0.05)
                rate = (self.meas.values['decimated_rate_hz'] +
                        self.meas.values['wideband_rate_hz'])
                most = max(DEC_QUEUE_MIN, int(DEC_QUEUE_S * rate))
                while len(self._dec_queue) > most:
                    self._dec_queue.popleft()
                    self.stats['decimated_dropped'] += 1
                self._dec_queue.extend(zip(ready, keys, data, log))
                self._dec_cv.notify()
            d = total
        for j0 in range(0, n, size):
            first = blk.first + j0
            last = first + min(size, n - j0) - 1
            try:
                # unpaced: the decimated samples completed within this block, each logged at
                # the time its last input sample exists (the log times stay in order)
                while d < total and ready[d] <= last:
                    write(keys[d], data[d], log[d])
                    d += 1
                lateness = self._pace(last, first, count=True) if paced else 0.0
                if lateness is None:
                    return False
                if j0 == 0 and blk.events:
                    self._write_events(blk.events)
                stamp, t_last = ns(first), ns(last)
                write('displacement', self.cloud.pack(stamp, meas[:, j0:j0 + size]), t_last)
                write('clock', M.clock_fast(t_last), t_last)
                write('state', self._state(blk, last - blk.first, t_last), t_last)
                if last >= self._next_spectrum and last >= self.meas.values['spectrum_size']:
                    spec = self.meas.spectrum(last)
                    if spec is not None:
                        write('spectrum', M.spectrum(*spec), t_last)
                        amp, df = spec
                        f = np.arange(amp.shape[1]) * df
                        for key, row in (('spectrum_x', 0), ('spectrum_y', 1)):
                            write(key, self._polygon[key].pack(t_last, f, amp[row] * 1e-6),
                                  t_last)
                        with self._lock:
                            self.stats['spectra'] += 1
                    self._harmonics(blk, last, t_last)
                    self._next_spectrum = last + max(1, int(round(
                        self.fs / self.meas.values['spectrum_rate_hz'])))
            except Exception as exc:
                if self._sink_failed(exc):
                    return False
                raise
            with self._lock:
                st = self.stats
                st['blocks'] += 1
                st['samples'] += last - first + 1
                st['published_index'] = last
                st['clipped'] = self.meas.clipped
                st['max_lateness'] = max(st['max_lateness'], lateness)
        if not paced:
            with self._lock:
                self.stats['decimated'] += int(blk.dec_k.size)
        return True

    def _state(self, blk, j: int, t_ns: int) -> bytes:
        """spindle/state at row ``j`` of ``blk``: the shaft angle and speed there (the speed
        linear over the chunk: a ramp's), the target speed, the fits as simulated."""
        n = blk.states.shape[0]
        omega = blk.omega0 + (blk.omega1 - blk.omega0) * (j + 1) / n
        built = self.integ.built_op              # the fits the current system was built with
        pos = [float(blk.angles[j]) % (2 * math.pi), 0.0, built.clearance, built.interference,
               float(self.integ.model.unbalance)]
        vel = [omega, self.integ.omega_target, 0.0, 0.0, 0.0]
        return self._joints.pack(t_ns, pos, vel)

    def _harmonics(self, blk, last: int, t_ns: int) -> None:
        """1X / 2X amplitudes and phases (vibrometer/harmonics/...), while not ramping."""
        if not blk.steady:
            return
        h = self.meas.harmonics(last, blk.omega1 * 30 / math.pi)
        if h is None:
            return
        for o in (1, 2):
            amp, phase = h[o]
            self.sink.write(f'amplitude_{o}x', self.v3(t_ns, float(amp[0]), float(amp[1])), t_ns)
            self.sink.write(f'phase_{o}x', self.v3(t_ns, float(phase[0]), float(phase[1])),
                            t_ns)

    def _sink_failed(self, exc) -> bool:
        """True (and the engine stopping) when ``exc`` came from a sink that is gone."""
        if self._stop.is_set() or not self.sink.ok():
            self.sink_error = exc
            self._stop.set()
            return True
        return False

    def _decimated_loop(self) -> None:
        """The decimated stream on its own schedule: each sample when the sample it needs is
        due (the publish thread's pacing anchor). After a stall (a descheduled process, a
        loaded machine) it catches up at DEC_CATCHUP times each topic's rate: every DEC_PAUSE_S
        what is due goes out, at most DEC_CATCHUP x rate x DEC_PAUSE_S per topic (3 of the
        1 kHz stream, 12 of the 4 kHz one), never in a burst: a default-QoS subscriber (keep
        last 10) keeps every sample. (One wake-up per millisecond, not per sample: under load
        every wake-up waits for the CPU and the GIL, which per sample would never catch up.)"""
        os_thread_name('spindle.decim')
        q, cv, write = self._dec_queue, self._dec_cv, self.sink.write
        fs, caps = self.fs, (None, 0, 0)
        while not self._stop.is_set():
            rtf, anchor = self._rtf, self._anchor
            if rtf > 0:
                if anchor is None:              # the publish thread has not paced yet
                    time.sleep(0.001)
                    continue
                # what is due now: at most cap_dec / cap_wide of each topic (below)
                limit = (anchor[1] + (time.monotonic() - anchor[0]) * rtf) * fs
                vals = self.meas.values
                key = (rtf, vals['decimated_rate_hz'], vals['wideband_rate_hz'])
                if caps[0] != key:
                    caps = (key,) + tuple(max(2, math.ceil(DEC_CATCHUP * r * max(rtf, 1.0) *
                                                           DEC_PAUSE_S)) for r in key[1:])
                _, cap_dec, cap_wide = caps
            else:
                limit = math.inf
                cap_dec = cap_wide = math.inf
            n_dec = n_wide = 0
            with cv:
                if not q:
                    cv.wait(0.1)
                    continue
                head = q[0][0]
                group = []
                while q and q[0][0] <= limit:
                    if q[0][1] == 'decimated':
                        if n_dec >= cap_dec:
                            break
                        n_dec += 1
                    else:
                        if n_wide >= cap_wide:
                            break
                        n_wide += 1
                    group.append(q.popleft())
                if group:
                    cv.notify()
            if not group:                       # the next is not due yet: sleep until it is
                wait = anchor[0] + (head / fs - anchor[1]) / rtf - time.monotonic()
                time.sleep(min(max(wait, 0.0), WAIT_SLICE_S))
                continue
            try:
                for _, key, data, log_ns in group:
                    write(key, data, log_ns)
            except Exception as exc:
                if self._sink_failed(exc):
                    return
                raise
            if n_dec:
                with self._lock:
                    self.stats['decimated'] += n_dec
            if rtf > 0:
                time.sleep(DEC_PAUSE_S)
        self._drain_decimated()

    def _drain_decimated(self) -> None:
        """At the stop: what is queued of the samples already published goes out (a recording
        then holds the decimated stream up to its last published sample, however far the
        decimated thread was behind)."""
        q, cv = self._dec_queue, self._dec_cv
        self._published_all.wait(DRAIN_WAIT_S)
        with self._lock:
            last = self.stats['published_index']
        with cv:
            group = []
            while q and q[0][0] <= last:
                group.append(q.popleft())
        try:
            for _, key, data, log_ns in group:
                self.sink.write(key, data, log_ns)
        except Exception as exc:
            if self._sink_failed(exc):
                return
            raise
        with self._lock:
            self.stats['decimated'] += sum(1 for g in group if g[1] == 'decimated')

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
