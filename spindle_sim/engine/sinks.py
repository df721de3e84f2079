"""Where the engine's messages go. A sink has ``write(key, data, log_ns)`` and ``ok()``.

``key`` names a topic of :data:`spindle_sim.interface.TOPICS`, ``data`` is the message's exact
CDR, ``log_ns`` its simulated publish time. The ROS node's sink publishes the bytes
(:mod:`spindle_sim.ros.node`); here are the file sinks:

* :class:`McapSink` writes a rosbag2-style MCAP with the node's topics, types and offered QoS
  (what ``spindle-sim simulate --out`` and the node's recordings are);
* :class:`BackgroundSink` hands another sink's writes to a thread through a bounded queue, so
  a slow or full disk never stalls the caller: what does not fit is counted as dropped, and a
  write error stops that sink (kept in :attr:`BackgroundSink.error`), never the simulation.
"""

from __future__ import annotations

import collections
import heapq
import os
import threading
import time
from pathlib import Path

from ..interface import TOPIC, TOPICS
from ..io.mcap_writer import BagWriter, QosProfile

QUEUE_MAX = 16384           # messages waiting for the writer at most (~3 s of the node's)
FLUSH_S = 0.02              # the background writer writes what came this often
REORDER_NS = 2_000_000_000  # log time the background writer holds to write in order (sim ns)


def resolve_path(path: str) -> str:
    """A directory (existing, or ending in '/', or without a suffix) gets a time-stamped file
    name inside it; an existing file is never overwritten (a suffix _1, _2, ... is added)."""
    p = Path(os.path.expanduser(path))
    if path.endswith(os.sep) or p.is_dir() or not p.suffix:
        p.mkdir(parents=True, exist_ok=True)
        now = time.time()
        p = p / (time.strftime('spindle_sim_%Y%m%d-%H%M%S', time.localtime(now))
                 + f'.{int(now * 1000) % 1000:03d}.mcap')
    base, k = p, 0
    while p.exists():
        k += 1
        p = base.with_name(f'{base.stem}_{k}{base.suffix}')
    return str(p)


class McapSink:
    """The topics ``keys`` (default: all) written to ``path``; names as given in ``names``
    ({key: resolved ROS name}), else the table's absolute names; offered QoS as given in
    ``qos`` ({key: :class:`~spindle_sim.interface.Qos`}, what the publishers really offer after
    QoS overrides), else the table's."""

    def __init__(self, path: str, keys=None, compression: str = 'none', names=None,
                 overwrite: bool = True, qos=None):
        keys = tuple(keys) if keys else tuple(t.key for t in TOPICS)
        self.names = {k: (names or {}).get(k, TOPIC[k].absolute) for k in keys}
        self.path = str(path)
        self.counts = dict.fromkeys(keys, 0)
        self._bag = BagWriter(self.path, compression=compression, overwrite=overwrite)
        try:
            for k in keys:
                q = (qos or {}).get(k) or TOPIC[k].qos
                self._bag.add_topic(self.names[k], TOPIC[k].type, QosProfile(
                    depth=q.depth, reliability=q.reliability, durability=q.durability))
        except BaseException:
            self._bag.close()
            raise

    def write(self, key: str, data: bytes, log_ns: int) -> None:
        name = self.names.get(key)
        if name is not None:
            self._bag.write(name, data, log_ns, log_ns)
            self.counts[key] += 1

    def write_many(self, items) -> None:
        """``write`` of each ``(key, data, log_ns)`` in order, through the writer's batch path
        (the same file, byte for byte)."""
        names, counts = self.names, self.counts
        keys = [k for k, _, _ in items if k in names]
        before = self._bag.message_count
        try:
            self._bag.write_many([(names[k], d, n) for k, d, n in items if k in names])
        finally:
            for k in keys[:self._bag.message_count - before]:   # all, or those before an error
                counts[k] += 1

    def ok(self) -> bool:
        return self._bag.error is None and not self._bag.closed

    @property
    def written(self) -> int:
        return self._bag.message_count

    def close(self) -> None:
        self._bag.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class BackgroundSink:
    """``inner``'s writes in a background thread; :meth:`close` writes what is queued and
    closes ``inner`` (from that thread: the writer finalizes its own file).

    The writer wakes every ``FLUSH_S`` and writes what came meanwhile, not once per message: a
    write is an append to a deque (no lock, no wake-up of the writer), and the node's ~5300
    messages a second cost the writer ~80 wake-ups a second instead of one per burst (1163 a
    second, each ~40 us of CPU on the development VM: ``bench/bench_recording.py``). Messages
    of topics ``inner`` does not record (its ``names``) are not queued."""

    def __init__(self, inner, log=None):
        self.inner = inner
        self.log = log
        self.error = ''
        self.dropped = 0
        self.written = 0
        self._queue = collections.deque()       # (key, data, log ns); None: close
        self._wake = threading.Event()          # close, or the queue half full: drain now
        self._room = threading.Condition()      # a drain made room (waiting writers)
        self._closed = False
        self._recorded = getattr(inner, 'names', None)   # inner's topics (None: every one)
        # not a daemon: a file still being finalized at exit is finished, not cut
        self._thread = threading.Thread(target=self._run, name='spindle_sim.record')
        self._thread.start()

    @property
    def path(self) -> str:
        return self.inner.path

    def write(self, key: str, data: bytes, log_ns: int, wait: bool = False) -> None:
        """Queue one message; when QUEUE_MAX are waiting, drop it (counted) or, with ``wait``
        (a simulation running as fast as possible: nothing is late, so nothing may be lost),
        wait for room."""
        recorded = self._recorded
        if self._closed or self.error or (recorded is not None and key not in recorded):
            return
        q = self._queue
        if len(q) >= QUEUE_MAX // 2:
            self._wake.set()
            while len(q) >= QUEUE_MAX:
                if not wait or not self.ok():
                    self.dropped += 1
                    return
                with self._room:                # (checked again under the lock: no lost
                    if len(q) >= QUEUE_MAX:     # notify between the check and the wait)
                        self._room.wait(0.1)
        q.append((key, data, int(log_ns)))

    def ok(self) -> bool:
        return not self.error and self._thread.is_alive()

    def _run(self) -> None:
        # The node's threads (blocks, decimated samples, the diagnostics timer) write at nearly
        # but not exactly log-time order (the decimated thread can lag the blocks by a few
        # hundred ms of simulated time): a heap holds REORDER_NS of log time, so the file's
        # messages are in log-time order (what a reader without the indexes sees).
        heap, seq, newest = [], 0, -1
        q, push, pop = self._queue, heapq.heappush, heapq.heappop
        closing = False
        try:
            from .integrator import os_thread_name
            os_thread_name('spindle.record')
            write = self.inner.write
            many = getattr(self.inner, 'write_many', None)   # (McapSink: the batch path)
            while not closing:
                self._wake.wait(FLUSH_S)
                self._wake.clear()
                while q:
                    item = q.popleft()
                    if item is None:
                        closing = True
                        break
                    push(heap, (item[2], seq, item))
                    seq += 1
                    if item[2] > newest:
                        newest = item[2]
                with self._room:
                    self._room.notify_all()
                ready = []
                while heap and (closing or heap[0][0] <= newest - REORDER_NS):
                    ready.append(pop(heap)[2])
                try:
                    if many is not None:
                        before = self.inner.written
                        try:
                            many(ready)
                        finally:
                            self.written += self.inner.written - before
                    else:
                        for item in ready:
                            write(*item)
                            self.written += 1
                except Exception as exc:              # noqa: BLE001 - report, keep simulating
                    self.error = f'recording to {self.path} stopped: {exc}'
                    if self.log:
                        self.log.error(self.error)
                    break
        except Exception as exc:                      # noqa: BLE001 - (the set-up above)
            self.error = self.error or f'recording to {self.path} stopped: {exc}'
        finally:
            # what was queued after the close's marker (a write racing close) or after an
            # error is counted as dropped, not lost silently; nothing waits on the queue
            self.dropped += sum(1 for item in q if item is not None)
            q.clear()
            with self._room:
                self._room.notify_all()
            try:
                self.inner.close()
            except Exception as exc:                  # noqa: BLE001 - report once
                if not self.error:
                    self.error = f'recording to {self.path}: closing failed: {exc}'

    def close(self, timeout: float = 10.0) -> None:
        """Write what is queued, then finalize. Idempotent; if the disk is still busy after
        ``timeout`` the file is finalized in the background."""
        self._closed = True
        if self._thread.is_alive():
            self._queue.append(None)
            self._wake.set()
            self._thread.join(timeout)
            if self._thread.is_alive() and self.log:
                self.log.warning(f'recording to {self.path}: still writing after {timeout:g} s; '
                                 'it is finalized in the background')


__all__ = ['McapSink', 'BackgroundSink', 'resolve_path']
