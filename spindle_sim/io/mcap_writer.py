"""A rosbag2-style (Jazzy) MCAP writer on the plain ``mcap`` writer, without a ROS runtime.

What it writes, as rosbag2's ``mcap`` storage plugin does (``rosbag2_storage_mcap``):

* header profile ``ros2``; chunked (768 KiB by default), chunk compression ``none`` (rosbag2's
  default), ``zstd`` or ``lz4``; message indexes, chunk indexes, statistics, summary offsets;
* one schema per type, named ``pkg/msg/Type``, encoding ``ros2msg``, the text rosbag2 builds
  (:func:`spindle_sim.io.msgdefs.message_definition`);
* one channel per topic, message encoding ``cdr``, metadata ``offered_qos_profiles`` (the QoS
  list as yaml-cpp dumps it, in the words of bag metadata version 9) and ``topic_type_hash``;
* messages with ``sequence`` 0 and the caller's ``log_time``/``publish_time`` (ns, sim clock);
* one ``rosbag2`` Metadata record whose ``serialized_metadata`` is the bag metadata YAML
  (version 9, every key), complete, written at close (none at open: an empty one would be a
  second record, and a reader takes the last; a file cut before close has none, which rosbag2
  and :mod:`.recover` accept).

The records are the ``mcap`` library's; this module adds what it lacks for rosbag2: the schema
text and hash, the QoS metadata (parsed back by rosbags' ``parse_qos``), the bag metadata, and
crash safety: every record goes straight to the OS (no user-space buffer), so a killed
process loses only the chunk being filled; ``fsync=True`` also syncs the file after every chunk.
:func:`spindle_sim.io.recover.recover` turns such a file into a complete one, copying its
undamaged chunks whole with :meth:`BagWriter.write_chunk` (``mcap``'s writer cannot).
"""

from __future__ import annotations

import contextlib
import errno as _errno
import os
import struct
import threading
from dataclasses import asdict, dataclass
from typing import Any, Iterable, Mapping, Sequence

import yaml
from mcap import __version__ as _MCAP_VERSION
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import Chunk, ChunkIndex, MessageIndex
from mcap.writer import CompressionType, IndexType
from mcap.writer import Writer as _McapWriter

from .. import __version__ as _SPINDLE_VERSION
from . import cdr
from .msgdefs import message_definition, normalize_type, type_hash

__all__ = [
    'COMPRESSIONS', 'DEFAULT_CHUNK_SIZE', 'DURATION_INFINITE', 'LIBRARY', 'QOS_CLOCK',
    'QOS_DEFAULT', 'QOS_LATCHED', 'QOS_SENSOR_DATA', 'BagWriter', 'QosProfile', 'RecordingError',
    'bag_metadata', 'dump_yaml', 'offered_qos_yaml', 'qos_from_yaml',
]

DEFAULT_CHUNK_SIZE = 768 * 1024
COMPRESSIONS = {'none': CompressionType.NONE, 'zstd': CompressionType.ZSTD,
                'lz4': CompressionType.LZ4}
LIBRARY = f'spindle_sim/{_SPINDLE_VERSION} mcap-python/{_MCAP_VERSION}'
# RMW_DURATION_INFINITE as rosbag2 Jazzy writes it: {sec: INT64_MAX // 1e9, nsec: remainder}.
DURATION_INFINITE = (9223372036, 854775807)
# a Message record's head: opcode, record length, channel id, sequence, log and publish time
_MESSAGE_HEAD = struct.Struct('<BQHIQQ')
_OPCODE_MESSAGE = int(Opcode.MESSAGE)
_TIME_MAX_NS = 9223372036854775807  # std::chrono::nanoseconds::max(), rosbag2's "no message yet"
_os_write = os.write  # indirection so tests can inject write failures

_HISTORY = ('keep_last', 'keep_all', 'system_default', 'unknown')
_RELIABILITY = ('reliable', 'best_effort', 'system_default', 'best_available', 'unknown')
_DURABILITY = ('volatile', 'transient_local', 'system_default', 'best_available', 'unknown')
_LIVELINESS = ('automatic', 'manual_by_topic', 'system_default', 'best_available', 'unknown')

class RecordingError(OSError):
    """Writing the recording failed (unwritable path, disk full ...); names the file."""


# --- QoS ----------------------------------------------------------------------------------------

def _duration(v: Any, name: str) -> tuple[int, int]:
    if isinstance(v, Mapping):
        v = (v.get('sec'), v.get('nsec'))
    try:
        sec, nsec = (int(x) for x in v)
    except (TypeError, ValueError):
        raise ValueError(f'QoS {name} must be (sec, nsec) integers, got {v!r}') from None
    if sec < 0 or nsec < 0:
        raise ValueError(f'QoS {name} must not be negative, got {v!r}')
    return sec, nsec


@dataclass(frozen=True)
class QosProfile:
    """An offered QoS profile in rosbag2's words (``offered_qos_profiles`` entries)."""

    history: str = 'keep_last'
    depth: int = 10
    reliability: str = 'reliable'
    durability: str = 'volatile'
    deadline: tuple[int, int] = DURATION_INFINITE
    lifespan: tuple[int, int] = DURATION_INFINITE
    liveliness: str = 'automatic'
    liveliness_lease_duration: tuple[int, int] = DURATION_INFINITE
    avoid_ros_namespace_conventions: bool = False

    def __post_init__(self) -> None:
        for name, allowed in (('history', _HISTORY), ('reliability', _RELIABILITY),
                              ('durability', _DURABILITY), ('liveliness', _LIVELINESS)):
            if getattr(self, name) not in allowed:
                raise ValueError(f'QoS {name} {getattr(self, name)!r} is not one of '
                                 f'{", ".join(allowed)}')
        if not isinstance(self.depth, int) or isinstance(self.depth, bool) or self.depth < 0:
            raise ValueError(f'QoS depth must be a non-negative int, got {self.depth!r}')
        for name in ('deadline', 'lifespan', 'liveliness_lease_duration'):
            object.__setattr__(self, name, _duration(getattr(self, name), name))
        object.__setattr__(self, 'avoid_ros_namespace_conventions',
                           bool(self.avoid_ros_namespace_conventions))

    def as_dict(self) -> dict[str, Any]:
        """The mapping in rosbag2's key order (``qos.cpp``, ``convert<Rosbag2QoS>::encode``)."""
        return {k: {'sec': v[0], 'nsec': v[1]} if isinstance(v, tuple) else v
                for k, v in asdict(self).items()}


QOS_DEFAULT = QosProfile()
QOS_SENSOR_DATA = QosProfile(depth=5, reliability='best_effort')
QOS_CLOCK = QosProfile(depth=1, reliability='best_effort')  # rclcpp::ClockQoS
QOS_LATCHED = QosProfile(depth=1, durability='transient_local')


# --- YAML in yaml-cpp's block layout ------------------------------------------------------------

class _YamlCppLayout(yaml.SafeDumper):
    """PyYAML with sequences indented under their key, as yaml-cpp's ``Dump`` writes them."""

    def increase_indent(self, flow: bool = False, indentless: bool = False):
        return super().increase_indent(flow, False)


def dump_yaml(obj: Any) -> str:
    """Block YAML in yaml-cpp's layout (2-space indent, ``- `` items, no final newline)."""
    return yaml.dump(obj, Dumper=_YamlCppLayout, default_flow_style=False, sort_keys=False,
                     allow_unicode=True, width=2**31).rstrip('\n')


def offered_qos_yaml(profiles: Iterable[QosProfile]) -> str:
    """The ``offered_qos_profiles`` channel metadata string (``serialize_rclcpp_qos_vector``)."""
    return dump_yaml([p.as_dict() for p in profiles])


def qos_from_yaml(text: str) -> list[QosProfile]:
    """Parse an ``offered_qos_profiles`` string (version 8 numbers or version 9 words, by
    rosbags' ``parse_qos``); ValueError if malformed."""
    from rosbags.rosbag2.metadata import parse_qos

    def word(policy: Any, allowed: tuple[str, ...]) -> str:
        return policy.name.lower() if policy.name.lower() in allowed else 'unknown'
    try:
        return [QosProfile(word(q.history, _HISTORY), q.depth, word(q.reliability, _RELIABILITY),
                           word(q.durability, _DURABILITY), tuple(q.deadline), tuple(q.lifespan),
                           word(q.liveliness, _LIVELINESS), tuple(q.liveliness_lease_duration),
                           q.avoid_ros_namespace_conventions) for q in parse_qos(text)]
    except Exception as exc:  # rosbags' ReaderError, KeyError, TypeError ...
        raise ValueError(f'offered_qos_profiles is not a list of QoS profiles: {exc}') from None


@dataclass
class _Topic:
    name: str
    type: str
    channel_id: int
    qos: list[QosProfile]
    type_hash: str
    serialization_format: str = 'cdr'
    count: int = 0


def bag_metadata(file_name: str, topics: Sequence[_Topic] = (), message_count: int = 0,
                 start_ns: int | None = None, end_ns: int | None = None,
                 custom_data: Mapping[str, str] | None = None,
                 ros_distro: str = 'jazzy') -> dict[str, Any]:
    """The rosbag2 bag metadata (version 9) as a mapping, keys in rosbag2's order."""
    start = _TIME_MAX_NS if start_ns is None else int(start_ns)
    duration = 0 if start_ns is None or end_ns is None else int(end_ns) - int(start_ns)
    return {
        'version': 9,
        'storage_identifier': 'mcap',
        'duration': {'nanoseconds': duration},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': message_count,
        'topics_with_message_count': [
            {'topic_metadata': {
                'name': t.name, 'type': t.type, 'serialization_format': t.serialization_format,
                'offered_qos_profiles': [q.as_dict() for q in t.qos],
                'type_description_hash': t.type_hash},
             'message_count': t.count}
            for t in topics],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [file_name],
        'files': [{'path': file_name, 'starting_time': {'nanoseconds_since_epoch': start},
                   'duration': {'nanoseconds': duration}, 'message_count': message_count}],
        'custom_data': dict(custom_data) if custom_data else None,
        'ros_distro': ros_distro,
    }


# --- the file -----------------------------------------------------------------------------------

class _DirectFile:
    """Unbuffered writes to a file descriptor, position tracked, errors named by file."""

    def __init__(self, path: str, overwrite: bool) -> None:
        self.path, self.pos, self.fd = path, 0, None
        flags = os.O_WRONLY | os.O_CREAT | getattr(os, 'O_CLOEXEC', 0)
        self.fd = self._os(os.open, 'cannot create the recording', path,
                           flags | (os.O_TRUNC if overwrite else os.O_EXCL), 0o644)

    def _os(self, fn, what: str, *args):
        try:
            return fn(*args)
        except OSError as exc:
            raise RecordingError(exc.errno, f'{what}: {exc.strerror}', self.path) from exc

    def write(self, data: Any) -> int:
        mv = memoryview(data).cast('B')
        total = mv.nbytes
        while mv.nbytes:
            n = self._os(_os_write, f'cannot write the recording at byte {self.pos}', self.fd,
                         mv)
            self.pos += n
            mv = mv[n:]
        return total

    def tell(self) -> int:
        return self.pos

    def flush(self) -> None:
        pass

    def sync(self) -> None:
        self._os(os.fsync, 'cannot sync the recording', self.fd)

    def close(self) -> None:
        fd, self.fd = self.fd, None
        if fd is not None:
            self._os(os.close, 'cannot close the recording', fd)


class BagWriter:
    """Write a rosbag2-compatible ``.mcap`` file (see the module docstring).

    ``path`` is the file itself (``ros2 bag info/play`` accept a bare ``.mcap``); it is
    replaced if it exists (``overwrite=False``: refuse). ``compression`` is ``none`` (rosbag2's
    default), ``zstd`` or ``lz4``; ``chunk_size`` the uncompressed bytes after which a chunk is
    finished and written. ``fsync=True`` syncs the file after every chunk (power-loss safety;
    a killed process loses at most the chunk being filled either way). ``ros_distro`` defaults
    to ``$ROS_DISTRO`` or ``jazzy``; ``custom_data`` goes to the bag metadata; ``prefixes``
    overrides the ament prefixes for message definitions; ``metadata_file_name`` the file name
    the bag metadata records (default: the file's own name).

    Errors writing the file raise :class:`RecordingError` (an ``OSError`` naming the file);
    the writer then refuses further writes, and :meth:`close` only releases the file.
    Calls are serialised by a lock, so several executor threads may share one writer.

    Read-only attributes: ``message_count`` (messages accepted), ``flushed_count`` (those in
    finished chunks: what a crash now would keep), ``chunk_count``, ``closed`` and ``error``
    (what stopped the recording, or None).
    """

    def __init__(self, path: str | os.PathLike, compression: str = 'none',
                 chunk_size: int = DEFAULT_CHUNK_SIZE, *, overwrite: bool = True,
                 fsync: bool = False, ros_distro: str | None = None,
                 custom_data: Mapping[str, str] | None = None, library: str = LIBRARY,
                 prefixes: tuple[str, ...] | None = None,
                 metadata_file_name: str | None = None) -> None:
        if compression not in COMPRESSIONS:
            raise ValueError(
                f'compression {compression!r} is not one of {", ".join(COMPRESSIONS)}')
        if not isinstance(chunk_size, int) or chunk_size < 1:
            raise ValueError(f'chunk_size must be a positive int of bytes, got {chunk_size!r}')
        self.path = os.fspath(path)
        self.compression = compression
        self.chunk_size = chunk_size
        self._fsync = fsync
        self._ros_distro = ros_distro or os.environ.get('ROS_DISTRO') or 'jazzy'
        self._custom = dict(custom_data) if custom_data else None
        self._prefixes = prefixes
        self._file_name = metadata_file_name or os.path.basename(self.path)
        self._lock = threading.Lock()
        self._topics: dict[str, _Topic] = {}
        self._schemas: dict[tuple[str, str, bytes], int] = {}
        self.message_count = self.flushed_count = self.chunk_count = 0
        self._start: int | None = None
        self._end: int | None = None
        self.error: BaseException | None = None
        self.closed = False
        self._file = _DirectFile(self.path, overwrite)
        try:
            self._mcap = _McapWriter(self._file, chunk_size=chunk_size,
                                     compression=COMPRESSIONS[compression],
                                     index_types=IndexType.ALL, use_chunking=True,
                                     enable_crcs=True)
            self._mcap.start(profile='ros2', library=library)
        except BaseException as exc:
            self.error = exc
            self.closed = True
            self._close_file_quietly()
            raise

    @property
    def topics(self) -> dict[str, str]:
        """Topic name -> type name."""
        return {t.name: t.type for t in self._topics.values()}

    # -- setup
    def add_topic(self, name: str, type_name: str,
                  qos: QosProfile | Sequence[QosProfile] | None = None, *,
                  type_description_hash: str | None = None) -> int:
        """Register a topic of ROS type ``type_name``; returns its channel id."""
        if not isinstance(name, str) or not name.startswith('/'):
            raise ValueError(f'topic name must be fully qualified (start with "/"), got {name!r}')
        full = normalize_type(type_name)
        single = isinstance(qos, str) or not isinstance(qos, Sequence)  # (None: the default)
        profiles = [QOS_DEFAULT if qos is None else qos] if single else list(qos)
        if not all(isinstance(q, QosProfile) for q in profiles):
            raise TypeError('qos must be a QosProfile or a sequence of them')
        with self._lock:
            self._check_open()
            if name in self._topics:
                if self._topics[name].type != full:
                    raise ValueError(f'topic {name} already recorded as {self._topics[name].type}'
                                     f', not {full}')
                return self._topics[name].channel_id
            hsh = type_description_hash or type_hash(full, self._prefixes)
            meta = {'offered_qos_profiles': offered_qos_yaml(profiles), 'topic_type_hash': hsh}
            return self._register(_Topic(name, full, 0, profiles, hsh), 'ros2msg',
                                  message_definition(full, self._prefixes).encode(), meta)[1]

    def add_channel_raw(self, name: str, type_name: str, schema_encoding: str,
                        schema_data: bytes, message_encoding: str,
                        metadata: Mapping[str, str]) -> tuple[int, int]:
        """Register a channel verbatim (schema text and metadata as found in another file);
        returns its (schema id, channel id)."""
        with self._lock:
            self._check_open()
            if name in self._topics:
                raise ValueError(f'topic {name} is already registered')
            meta = {str(k): str(v) for k, v in metadata.items()}
            try:
                qos = qos_from_yaml(meta.get('offered_qos_profiles', ''))
            except ValueError:
                qos = []
            topic = _Topic(name, type_name, 0, qos, meta.get('topic_type_hash', ''),
                           message_encoding)
            return self._register(topic, schema_encoding, bytes(schema_data), meta)

    def _register(self, t: _Topic, schema_encoding: str, schema_data: bytes,
                  meta: dict[str, str]) -> tuple[int, int]:
        """The schema (once for each text) and the channel of ``t``; (schema id, channel id)."""
        key = (schema_encoding, t.type, schema_data)
        if key not in self._schemas:
            self._schemas[key] = self._guard(self._mcap.register_schema, t.type,
                                             schema_encoding, schema_data)
        t.channel_id = self._guard(self._mcap.register_channel, t.name, t.serialization_format,
                                   self._schemas[key], meta)
        self._topics[t.name] = t
        return self._schemas[key], t.channel_id

    # -- writing
    def write(self, topic: str, data: Any, log_time_ns: int,
              publish_time_ns: int | None = None) -> None:
        """Append one serialized (CDR) message; times in ns of the simulated clock."""
        with self._lock:
            self._check_open()
            t = self._topics.get(topic)
            if t is None:
                raise ValueError(f'unknown topic {topic!r}: call add_topic first')
            if not isinstance(data, (bytes, bytearray)):
                data = memoryview(data).cast('B')  # TypeError here, before anything is written
            log_time = int(log_time_ns)
            pub_time = log_time if publish_time_ns is None else int(publish_time_ns)
            if not (0 <= log_time < 2**64 and 0 <= pub_time < 2**64):
                raise ValueError(f'message times must be in [0, 2**64) ns, got {log_time_ns}, '
                                 f'{publish_time_ns}')
            chunk = self._chunked(self._mcap.add_message, t.channel_id, log_time, data, pub_time,
                                  0)
            t.count += 1
            self.message_count += 1
            if chunk:
                self.flushed_count = self.message_count
            if self._start is None or log_time < self._start:  # (inline: the hot path)
                self._start = log_time
            if self._end is None or log_time > self._end:
                self._end = log_time

    def write_many(self, items: Iterable[tuple[str, Any, int]]) -> None:
        """Append serialized messages ``(topic, data, log_time_ns)`` in order, each published at
        its log time: the same file, byte for byte, as :meth:`write` one by one (tested), at a
        fraction of the cost (1.3 us a message against 8.1: the recorder writes ~5300 a second).
        ``mcap``'s Writer (1.6.0 pinned) builds each Message record through several calls; here
        its statistics, the chunk's message index and the record go in as its ``add_message``
        and ``ChunkBuilder.add_message`` put them, and a full chunk is finalized by the
        Writer itself. An error stops at that message: the ones before it are written."""
        with self._lock:
            self._check_open()
            w = self._mcap
            cb = w._Writer__chunk_builder
            st = w._Writer__statistics
            limit = w._Writer__chunk_size
            if cb is None:                                # (never: BagWriter always chunks)
                raise RuntimeError('write_many needs a chunked mcap Writer')
            counts, topics, head = st.channel_message_counts, self._topics, _MESSAGE_HEAD.pack
            indices = cb.message_indices
            buf = cb.record_writer._buffer
            for topic, data, log_time_ns in items:
                t = topics.get(topic)
                if t is None:
                    raise ValueError(f'unknown topic {topic!r}: call add_topic first')
                if not isinstance(data, (bytes, bytearray)):
                    data = memoryview(data).cast('B')
                log = int(log_time_ns)
                if not 0 <= log < 2**64:
                    raise ValueError(f'message times must be in [0, 2**64) ns, got {log_time_ns}')
                ch = t.channel_id
                # Writer.add_message: the file's statistics
                if st.message_count == 0 or log < st.message_start_time:
                    st.message_start_time = log
                if log > st.message_end_time:
                    st.message_end_time = log
                counts[ch] += 1
                st.message_count += 1
                # ChunkBuilder.add_message: the chunk's times, its message index, the record
                if cb.num_messages == 0 or log < cb.message_start_time:
                    cb.message_start_time = log
                if log > cb.message_end_time:
                    cb.message_end_time = log
                index = indices.get(ch)
                if index is None:
                    index = indices[ch] = MessageIndex(channel_id=ch, records=[])
                index.records.append((log, buf.tell()))
                cb.num_messages += 1
                buf.write(head(_OPCODE_MESSAGE, 22 + len(data), ch, 0, log, log))
                buf.write(data)
                chunk = False
                if buf.tell() > limit:                    # the Writer finalizes the chunk
                    chunk = self._chunked(w._Writer__maybe_finalize_chunk)
                    buf = cb.record_writer._buffer        # (a new one after the chunk)
                # counted once it is in (a failed chunk write raised above), as write() does
                t.count += 1
                self.message_count += 1
                if chunk:
                    self.flushed_count = self.message_count
                if self._start is None or log < self._start:
                    self._start = log
                if self._end is None or log > self._end:
                    self._end = log

    def write_chunk(self, chunk: Chunk, indexes: Sequence[MessageIndex]) -> None:
        """Append ``chunk``, a Chunk record read from another file, as it is (same bytes), with
        its message indexes (offsets into its records), after the chunk being filled. The caller
        checks that this is valid: its schema and channel ids are this file's, its times its
        messages'. (``mcap``'s Writer, 1.6.0 pinned, has no call for it: the schemas and channels
        it holds for its next chunk go first, outside any, and its chunk index and statistics
        are extended as its ``__finalize_chunk`` does.)
        """
        with self._lock:
            self._check_open()
            self._chunked(self._mcap.flush)
            self._chunked(self._append_chunk, chunk, indexes)
            start, end = chunk.message_start_time, chunk.message_end_time
            self._start = start if self._start is None else min(self._start, start)
            self._end = end if self._end is None else max(self._end, end)

    def write_msg(self, topic: str, value: Any, log_time_ns: int | None = None,
                  publish_time_ns: int | None = None) -> None:
        """Encode ``value`` (a :mod:`spindle_sim.io.cdr` message) and write it.

        ``log_time_ns`` defaults to the message's ``header.stamp`` (``clock`` for Clock).
        """
        t = self._topics.get(topic)
        if t is None:
            raise ValueError(f'unknown topic {topic!r}: call add_topic first')
        vtype = cdr.type_name_of(value)
        if vtype != t.type:
            raise TypeError(f'topic {topic} records {t.type}, got a {vtype}')
        if log_time_ns is None:
            if hasattr(value, 'header'):
                log_time_ns = value.header.stamp.to_ns()
            elif isinstance(value, cdr.Clock):
                log_time_ns = value.clock.to_ns()
            else:
                raise ValueError(f'{vtype} has no stamp: give log_time_ns')
        self.write(topic, cdr.encode(vtype, value), log_time_ns, publish_time_ns)

    def flush(self) -> None:
        """Finish the chunk being filled now (so a crash cannot lose it)."""
        with self._lock:
            self._check_open()
            self._chunked(self._mcap.flush)

    def close(self) -> None:
        """Finish the file (final chunk, metadata, summary, footer). Idempotent.

        Raises :class:`RecordingError` at most once; after an earlier write error it only
        releases the file (which :func:`~spindle_sim.io.recover.recover` can repair).
        """
        with self._lock:
            if self.closed:
                return
            self.closed = True
            if self.error is not None:
                return self._close_file_quietly()
            self._chunked(self._mcap.flush)
            self._guard(self._write_metadata)
            self._guard(self._mcap.finish)
            if self._fsync:
                self._guard(self._file.sync)
            self._guard(self._file.close)

    def __enter__(self) -> 'BagWriter':
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            self.close()
        except Exception:  # do not mask the error that ended the with block
            if exc_type is None:
                raise

    # -- internals
    def _check_open(self) -> None:
        if self.error is not None:
            raise RecordingError(getattr(self.error, 'errno', None) or _errno.EIO,
                                 f'the recording stopped after an earlier error ({self.error})',
                                 self.path)
        if self.closed:
            raise ValueError(f'{self.path}: the recording is closed')

    def _guard(self, fn, *args):
        try:
            return fn(*args)
        except BaseException as exc:
            self.error = exc
            self._close_file_quietly()
            if isinstance(exc, OSError) and not isinstance(exc, RecordingError):
                raise RecordingError(exc.errno, str(exc), self.path) from exc
            raise

    def _chunked(self, fn, *args) -> bool:
        """``fn`` through :meth:`_guard`; True, chunk counted (and synced), if it wrote one."""
        before = self._file.pos
        self._guard(fn, *args)
        if self._file.pos == before:
            return False
        self.chunk_count += 1
        self.flushed_count = self.message_count
        if self._fsync:
            self._guard(self._file.sync)
        return True

    def _append_chunk(self, chunk: Chunk, indexes: Sequence[MessageIndex]) -> None:
        w = self._mcap
        self._file.write(w._Writer__chunk_builder.end())  # no messages: valid outside a chunk
        start, out = self._file.pos, RecordBuilder()
        chunk.write(out)
        length, offsets = out.count, {}
        for i in indexes:
            offsets[i.channel_id] = start + out.count
            i.write(out)
        self._file.write(out.end())
        w._Writer__chunk_indices.append(ChunkIndex(
            chunk_length=length, chunk_start_offset=start, compression=chunk.compression,
            compressed_size=len(chunk.data), message_end_time=chunk.message_end_time,
            message_index_length=self._file.pos - start - length,
            message_index_offsets=offsets, message_start_time=chunk.message_start_time,
            uncompressed_size=chunk.uncompressed_size))
        st = w._Writer__statistics
        st.message_start_time = (min(st.message_start_time, chunk.message_start_time)
                                 if st.message_count else chunk.message_start_time)
        st.message_end_time = max(st.message_end_time, chunk.message_end_time)
        st.chunk_count += 1
        by_id = {t.channel_id: t for t in self._topics.values()}
        for i in indexes:
            by_id[i.channel_id].count += len(i.records)
            st.channel_message_counts[i.channel_id] += len(i.records)
            st.message_count += len(i.records)
            self.message_count += len(i.records)

    def _write_metadata(self) -> None:
        meta = bag_metadata(self._file_name, list(self._topics.values()), self.message_count,
                            self._start, self._end, self._custom, self._ros_distro)
        self._mcap.add_metadata('rosbag2', {'serialized_metadata': dump_yaml(meta)})

    def _close_file_quietly(self) -> None:
        with contextlib.suppress(OSError):
            self._file.close()
