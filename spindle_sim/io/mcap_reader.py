"""Read ROS 2 MCAP files, complete or cut short, without a ROS runtime, through ``mcap``.

A complete file (footer, summary with chunk indexes) is read by ``mcap``'s ``SeekingReader``
(chunk CRCs checked) in log-time order. A file without a usable summary (the writer was killed,
the disk filled up, the copy was cut) is read record by record by ``mcap``'s non-seeking
``StreamReader``. CDR payloads are decoded by :mod:`.cdr` (rosbags) or, for types outside the
Jazzy typestore, by mcap-ros2-support's dynamic decoder.

What this module adds to the libraries:

* the ``ros2`` profile checks: profile ``ros2``, schema encodings of ROS 2, message encoding
  ``cdr``, a schema for every channel; a violation raises :class:`McapFormatError` (a
  ``ValueError``) naming the file and the byte offset (the libraries accept any profile, or
  refuse a cut file without saying where it is cut);
* a cut file yields every message of every complete chunk and stops at the first record that is
  cut off or damaged; :attr:`BagReader.status` then has ``truncated=True`` and ``stopped_at``
  (the byte offset where reading stopped), and a :class:`TruncatedMcapWarning` is issued
  (``mcap`` raises ``EndOfFile`` and forgets what it read, rosbags refuses the file);
* :meth:`BagReader.records` with ``skip_damaged=True``: a damaged chunk (CRC mismatch, does not
  decompress, malformed records) is reported and skipped, reading goes on (what recovery needs;
  the libraries' readers stop at the first bad chunk).
"""

from __future__ import annotations

import functools
import os
import struct
import warnings
from dataclasses import dataclass, field
from typing import Any, Callable, Iterator

from mcap.exceptions import EndOfFile, McapError
from mcap.reader import SeekingReader
from mcap.records import (Channel, Chunk, DataEnd, Footer, Header, Message, Metadata, Schema,
                          Statistics)
from mcap.stream_reader import StreamReader, breakup_chunk

from . import cdr

__all__ = [
    'MAGIC', 'BagMessage', 'BagReader', 'McapFormatError', 'ReadStatus', 'TruncatedMcapWarning',
    'iter_messages',
]

MAGIC = b'\x89MCAP0\r\n'
ROS2_SCHEMA_ENCODINGS = ('ros2msg', 'ros2idl', 'omgidl')
_BROKEN = (McapError, struct.error, ValueError, UnicodeDecodeError, MemoryError, KeyError,
           IndexError)


class McapFormatError(ValueError):
    """The file is not a usable ROS 2 MCAP file; names the file and the byte offset."""

    def __init__(self, path: str, offset: int | None, message: str) -> None:
        self.path = path
        self.offset = offset
        where = f' at byte {offset}' if offset is not None else ''
        super().__init__(f'{path}{where}: {message}')


class TruncatedMcapWarning(UserWarning):
    """Only part of the file could be read (unfinished or cut-off MCAP)."""


@dataclass
class ReadStatus:
    """How much of the file was read. ``truncated``: reading stopped before the file's end."""

    path: str
    file_size: int
    complete: bool = False  # footer present and, if any, summary valid
    used_summary: bool = False
    truncated: bool = False
    stopped_at: int | None = None
    reason: str = ''
    messages: int = 0
    chunks: int = 0
    skipped_messages: int = 0  # messages on channels the file never defined
    damaged_chunks: list[tuple[int, str]] = field(default_factory=list)  # (offset, why)
    notes: list[str] = field(default_factory=list)


@dataclass(frozen=True, slots=True)
class BagMessage:
    topic: str
    type: str
    log_time: int
    publish_time: int
    sequence: int
    channel_id: int
    data: Any  # the CDR payload
    value: Any  # decoded message, or None when reading raw


def _why(exc: BaseException) -> str:
    text = str(exc) or type(exc).__name__
    return 'chunk CRC mismatch' if 'crc validation failed' in text else text


class BagReader:
    """Open a ROS 2 MCAP file; iterate :meth:`messages`; see :attr:`status` afterwards."""

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = os.fspath(path)
        try:
            self._f = open(self.path, 'rb')
        except OSError as exc:
            raise OSError(exc.errno, f'cannot open the recording: {exc.strerror}',
                          self.path) from exc
        try:
            self._size = os.fstat(self._f.fileno()).st_size
            self.status = ReadStatus(self.path, self._size)
            self.schemas: dict[int, Schema] = {}
            self.channels: dict[int, Channel] = {}
            self.metadata: list[tuple[str, dict[str, str]]] = []
            self.statistics: Statistics | None = None  # the summary's, if used
            self._summary = None
            self._readable = True
            self._decoders: dict[int, Callable[[Any], Any]] = {}
            self._open()
        except BaseException:
            self._f.close()
            raise

    def close(self) -> None:
        self._f.close()

    def __enter__(self) -> 'BagReader':
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _error(self, offset: int | None, message: str) -> McapFormatError:
        return McapFormatError(self.path, offset, message)

    def _truncate(self, offset: int, reason: str) -> None:
        self.status.truncated = True
        self.status.stopped_at = offset
        self.status.reason = reason

    # -- opening
    def _open(self) -> None:
        f = self._f
        head = f.read(8)
        if head != MAGIC:
            if len(head) < 8 and MAGIC.startswith(head):
                self._readable = False
                return self._truncate(len(head), 'the file ends inside the MCAP magic')
            raise self._error(0, 'not an MCAP file (bad magic)')
        try:
            header = next(StreamReader(f, skip_magic=True, record_size_limit=self._size).records)
        except _BROKEN:
            self._readable = False
            return self._truncate(8, 'the header record is cut off')
        if not isinstance(header, Header):
            raise self._error(8, f'expected the MCAP header record, found {type(header).__name__}')
        if header.profile != 'ros2':
            raise self._error(8, f'profile is {header.profile!r}, not ros2 (not a ROS 2 bag)')
        footer = self._footer()
        if footer is None:
            return
        self.status.complete = True
        if footer.summary_start == 0:
            return self.status.notes.append('finished file without a summary: scanned')
        try:
            reader = SeekingReader(f, validate_crcs=True, record_size_limit=self._size)
            summary = reader.get_summary()
            metadata = [(m.name, dict(m.metadata)) for m in reader.iter_metadata()]
        except _BROKEN as exc:
            self.status.complete = False
            return self.status.notes.append(f'summary unreadable ({_why(exc)}): scanned')
        for record in (*summary.schemas.values(), *summary.channels.values()):
            self._add(record, footer.summary_start)  # (a channel after its schema)
        self.metadata, self.statistics = metadata, summary.statistics
        self._reader, self._summary = reader, summary
        self.status.used_summary = True

    def _footer(self) -> Footer | None:
        if self._size < 8 + 9 + 29 + 8:
            return None
        self._f.seek(self._size - 8)
        if self._f.read(8) != MAGIC:
            return None
        self._f.seek(self._size - 8 - 29)
        try:
            footer = next(StreamReader(self._f, skip_magic=True).records)
        except _BROKEN:
            return None
        return footer if isinstance(footer, Footer) else None

    def _add(self, record: Schema | Channel, at: int) -> None:
        """Keep a schema or channel after the ``ros2`` profile checks."""
        if isinstance(record, Schema):
            if record.encoding not in ROS2_SCHEMA_ENCODINGS:
                raise self._error(at, f'schema {record.name!r} has encoding {record.encoding!r}, '
                                  f'not a ROS 2 one ({", ".join(ROS2_SCHEMA_ENCODINGS)})')
            self.schemas.setdefault(record.id, record)
            return
        if record.id in self.channels:
            return
        if record.message_encoding != 'cdr':
            raise self._error(at, f'channel {record.topic!r} has message encoding '
                              f'{record.message_encoding!r}, not cdr')
        if record.schema_id not in self.schemas:
            raise self._error(at, f'channel {record.topic!r} refers to schema '
                              f'{record.schema_id}, which the file does not define before it')
        self.channels[record.id] = record

    # -- information
    def bag_metadata(self) -> dict | None:
        """The last ``rosbag2`` ``serialized_metadata`` parsed as YAML, or None."""
        import yaml
        for name, meta in reversed(self.metadata):
            if name == 'rosbag2' and 'serialized_metadata' in meta:
                return yaml.safe_load(meta['serialized_metadata'])
        return None

    def type_of(self, channel_id: int) -> str:
        return self.schemas[self.channels[channel_id].schema_id].name

    @property
    def topics(self) -> dict[str, str]:
        """Topic -> type of the channels known so far (all of them for a complete file)."""
        return {c.topic: self.type_of(c.id) for c in self.channels.values()}

    # -- decoding
    def decoder(self, channel_id: int) -> Callable[[Any], Any]:
        dec = self._decoders.get(channel_id)
        if dec is None:
            schema = self.schemas[self.channels[channel_id].schema_id]
            name = cdr._canon(schema.name)
            if name in cdr.TYPESTORE.types:  # (SUPPORTED_TYPES among them)
                fn = cdr.decode if name in cdr.SUPPORTED_TYPES else cdr.deserialize
                dec = functools.partial(fn, name)
            else:  # not in the Jazzy typestore: the schema text, by mcap-ros2-support
                from mcap_ros2.decoder import DecoderFactory
                dec = DecoderFactory().decoder_for('cdr', schema)
                if dec is None:
                    raise self._error(None, f'cannot decode {schema.name} ({schema.encoding})')
            self._decoders[channel_id] = dec
        return dec

    # -- iteration
    def messages(self, topics: Any = None, *, raw: bool = False) -> Iterator[BagMessage]:
        """Messages of ``topics`` (all if None): log-time order from the summary, else file
        order from a scan that stops at the first cut-off or damaged record."""
        wanted = None if topics is None else {topics} if isinstance(topics, str) else set(topics)
        self.status.messages = 0
        if self.status.used_summary:
            it = self._from_summary(wanted)
        else:
            it = ((at, m) for at, m in self.records() if isinstance(m, Message)
                  and (wanted is None or self.channels[m.channel_id].topic in wanted))
        for at, m in it:
            ch = self.channels[m.channel_id]
            value = None
            if not raw:
                try:
                    value = self.decoder(ch.id)(m.data)
                except ValueError as exc:
                    raise self._error(at, f'message on {ch.topic} at log time {m.log_time} '
                                      f'does not decode as {self.type_of(ch.id)}: {exc}') from None
            self.status.messages += 1
            yield BagMessage(ch.topic, self.type_of(ch.id), m.log_time, m.publish_time,
                             m.sequence, ch.id, m.data, value)
        if self.status.truncated:
            warnings.warn(TruncatedMcapWarning(
                f'{self.path}: incomplete MCAP, read {self.status.messages} messages, stopped at '
                f'byte {self.status.stopped_at} of {self._size}: {self.status.reason}'),
                stacklevel=2)

    def _from_summary(self, wanted: set | None) -> Iterator[tuple[int, Message]]:
        self.status.chunks = len(self._summary.chunk_indexes)
        try:
            for _, _, m in self._reader.iter_messages(wanted, log_time_order=True):
                yield None, m
        except _BROKEN as exc:
            end = self._f.tell()  # the reader has just read the chunk that failed
            at = next((c.chunk_start_offset for c in self._summary.chunk_indexes
                       if c.chunk_start_offset + c.chunk_length == end), None)
            raise self._error(at, _why(exc)) from None

    def records(self, *, skip_damaged: bool = False) -> Iterator[tuple[int, Any]]:
        """``(offset, record)`` in file order: schemas, channels, metadata, chunks (as
        ``Chunk``, once the schemas and channels in it are known), the messages of each good
        chunk after it (at the chunk's offset), message indexes, from ``mcap``'s non-seeking
        reader; the ``ros2`` checks applied, :attr:`status` kept. Reading stops at a cut-off
        record, and at a damaged chunk unless ``skip_damaged`` (then it comes as ``None``, is in
        ``status.damaged_chunks``, and reading goes on)."""
        if not self._readable:
            return
        f = self._f
        f.seek(8)
        it = StreamReader(f, skip_magic=True, emit_chunks=True,
                          record_size_limit=self._size).records
        pos, in_summary, st = 8, False, self.status
        while True:
            try:
                rec = next(it)
            except StopIteration:
                return
            except _BROKEN as exc:
                if pos == self._size:
                    reason = 'the file ends without a footer'
                elif isinstance(exc, EndOfFile):
                    reason = f'the record at byte {pos} is cut off at the end of the file'
                else:
                    reason = f'damaged record: {_why(exc)}'
                if in_summary:
                    reason += ' (in the summary section: all data was read)'
                return self._truncate(pos, reason)
            at, pos = pos, f.tell()
            if isinstance(rec, Footer):
                st.complete = True
                if self._size - pos != 8 or f.read(8) != MAGIC:
                    self._truncate(pos, 'the closing MCAP magic after the footer is missing or '
                                   'damaged (all data was read)')
                return
            if in_summary:
                continue
            if isinstance(rec, (Schema, Channel)):
                self._add(rec, at)
            elif isinstance(rec, Metadata):
                self.metadata.append((rec.name, dict(rec.metadata)))
            elif isinstance(rec, DataEnd):
                in_summary = True
            elif isinstance(rec, Chunk):
                try:
                    inner = breakup_chunk(rec, validate_crc=True)
                except Exception as exc:  # CRC, zstd/lz4 errors, malformed records
                    if not skip_damaged:
                        return self._truncate(at, _why(exc))
                    st.damaged_chunks.append((at, _why(exc)))
                    yield at, None
                    continue
                st.chunks += 1
                for r in inner:  # its schemas and channels are known when the chunk comes
                    if isinstance(r, (Schema, Channel)):
                        self._add(r, at)
                yield at, rec
                for r in inner:
                    if isinstance(r, Message):
                        if r.channel_id in self.channels:
                            yield at, r
                        else:
                            st.skipped_messages += 1
                continue
            elif isinstance(rec, Message) and rec.channel_id not in self.channels:
                st.skipped_messages += 1
                continue
            elif isinstance(rec, Statistics):
                continue
            yield at, rec


def iter_messages(path: str | os.PathLike, topics: Any = None) -> Iterator[tuple[str, str, int,
                                                                                    Any]]:
    """``(topic, type, log_time_ns, decoded)`` for each message (see :class:`BagReader`).

    A truncated file yields what can be read and then issues a :class:`TruncatedMcapWarning`
    naming the byte offset where reading stopped.
    """
    with BagReader(path) as reader:
        for m in reader.messages(topics):
            yield m.topic, m.type, m.log_time, m.value
