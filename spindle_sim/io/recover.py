"""Repair an unfinished or damaged MCAP recording (writer killed, disk full, copy cut, bad sector).

:func:`recover` reads the source record by record (``mcap``'s non-seeking reader, through
:meth:`~spindle_sim.io.mcap_reader.BagReader.records`) and writes what it can read, with the
source's schemas and channel metadata verbatim, to a new, complete, indexed file with a fresh
``rosbag2`` metadata record. An undamaged chunk is copied whole, without decoding (the Chunk record
as read: same compression, CRC and bytes; message indexes made from its records), where that is
valid: the output's ``compression`` is the chunk's, the output keeps the source's schema and
channel ids for it, its header matches its records; otherwise (another ``compression``, say) its
messages are taken out and written again (CDR bytes unchanged), as are those outside chunks. As the
official ``mcap recover`` does, a damaged chunk (CRC mismatch, does not decompress, malformed
records inside) is skipped and reading goes on; reading stops only where the file is cut off or a
record's framing is broken. What was skipped is reported: each chunk's offset and reason, and the
messages it held per topic (from the message index records that follow it, when they are intact).
The source is never modified; the output appears under its name only once it is complete (written
beside it, then renamed).

What this adds to the libraries: ``mcap`` has no recovery in Python (its readers stop at the
first damaged chunk; its writer cannot take a chunk whole), and the Go CLI is not obtainable
here; the output keeps rosbag2's layout (:class:`~spindle_sim.io.mcap_writer.BagWriter`), and the
report says what was lost.

Its command line is ``spindle-sim mcap-recover`` (:mod:`spindle_sim.features.recover.cli`).
"""

from __future__ import annotations

import contextlib
import errno
import os
import struct
from collections import Counter
from dataclasses import asdict, dataclass, field

from mcap.opcode import Opcode
from mcap.records import Chunk, Message, MessageIndex
from mcap.stream_reader import get_chunk_data_stream

from .mcap_reader import BagReader
from .mcap_writer import DEFAULT_CHUNK_SIZE, BagWriter

__all__ = ['RecoverResult', 'recover']

_RECORD, _MESSAGE = struct.Struct('<BQ'), struct.Struct('<HIQ')


def _message_indexes(records: bytes) -> tuple[dict[int, MessageIndex], bool]:
    """The message indexes of a chunk's (checked) records, as ``mcap``'s writer makes them, and
    whether it defines schemas or channels."""
    index: dict[int, MessageIndex] = {}
    pos, defines = 0, False
    while pos < len(records):
        op, length = _RECORD.unpack_from(records, pos)
        if op == Opcode.MESSAGE:
            cid, _, log_time = _MESSAGE.unpack_from(records, pos + 9)
            index.setdefault(cid, MessageIndex(cid, [])).records.append((log_time, pos))
        defines |= op in (Opcode.SCHEMA, Opcode.CHANNEL)
        pos += 9 + length
    return index, defines


@dataclass(frozen=True)
class RecoverResult:
    """What :func:`recover` found and wrote."""

    src: str
    dst: str
    messages: int
    topics: dict[str, int] = field(default_factory=dict)  # topic -> messages written
    channels: int = 0
    chunks_read: int = 0
    chunks_copied: int = 0  # of those, written whole (not decoded)
    source_size: int = 0
    source_complete: bool = False
    source_truncated: bool = False
    stopped_at: int | None = None  # byte offset in the source where reading stopped
    reason: str = ''
    # damaged chunks skipped: {'offset', 'reason', 'topics': {topic: messages}}
    skipped_chunks: list[dict] = field(default_factory=list)
    skipped_messages: dict[str, int] = field(default_factory=dict)  # topic -> messages lost

    def as_dict(self) -> dict:
        return asdict(self)


def recover(src: str | os.PathLike, dst: str | os.PathLike, *, compression: str = 'none',
            chunk_size: int = DEFAULT_CHUNK_SIZE, overwrite: bool = False,
            allow_empty: bool = True) -> RecoverResult:
    """Rewrite ``src`` (complete, cut or damaged) into a complete MCAP at ``dst``; its chunks
    are copied whole where the module docstring says, e.g. with ``compression`` theirs.

    Raises :class:`~spindle_sim.io.mcap_reader.McapFormatError` (ValueError) for input that is
    not a ROS 2 MCAP file, ``FileExistsError`` if ``dst`` exists (unless ``overwrite``),
    ``ValueError`` if no message could be read (unless ``allow_empty``; nothing is written then)
    and :class:`~spindle_sim.io.mcap_writer.RecordingError` (OSError) if ``dst`` cannot be
    written.
    """
    src, dst = os.fspath(src), os.fspath(dst)
    if os.path.realpath(src) == os.path.realpath(dst):
        raise ValueError(f'{dst}: the output must not be the input file')

    def refuse_existing() -> None:
        if not overwrite and os.path.lexists(dst):
            raise FileExistsError(errno.EEXIST, 'the output exists (--force replaces it)', dst)
    refuse_existing()
    tmp = os.path.join(os.path.dirname(os.path.abspath(dst)),
                       f'.{os.path.basename(dst)}.recovering-{os.getpid()}')
    with BagReader(src) as reader:
        try:
            meta = dict(reader.bag_metadata() or {})
        except Exception:  # a damaged metadata record must not stop a recovery
            meta = {}
        custom = meta.get('custom_data')
        writer = BagWriter(tmp, compression=compression, chunk_size=chunk_size, fsync=True,
                           ros_distro=str(meta.get('ros_distro') or 'jazzy'),
                           custom_data={str(k): str(v) for k, v in custom.items()}
                           if isinstance(custom, dict) else None,
                           metadata_file_name=os.path.basename(dst))
        st = reader.status
        try:
            ids: dict[int, tuple[int, int] | None] = {}  # source channel -> (schema, channel) here
            counts: Counter = Counter()

            def register() -> None:  # the channels known so far, in the source's order of ids
                for cid in sorted(reader.channels.keys() - ids.keys()):
                    ch = reader.channels[cid]
                    sch = reader.schemas[ch.schema_id]
                    ids[cid] = None if ch.topic in writer.topics else writer.add_channel_raw(
                        ch.topic, sch.name, sch.encoding, sch.data, ch.message_encoding,
                        ch.metadata)

            def copy(chunk: Chunk) -> bool:
                """Write ``chunk`` whole if that is valid here (its compression, its header true
                to its records, the source's ids kept for its channels, for all if it defines
                schemas or channels); whether it was."""
                if chunk.compression != {'none': ''}.get(compression, compression):
                    return False
                register()  # (with those defined in the chunk)
                stream, size = get_chunk_data_stream(chunk)
                index, defines = _message_indexes(stream.read(size))
                kept = {c for c, i in ids.items() if i == (reader.channels[c].schema_id, c)}
                times = [t for i in index.values() for t, _ in i.records]
                if (not times or size != chunk.uncompressed_size or not index.keys() <= kept
                        or (defines and len(kept) < len(ids))
                        or (min(times), max(times)) != (chunk.message_start_time,
                                                        chunk.message_end_time)):
                    return False
                writer.write_chunk(chunk, list(index.values()))
                for i in index.values():
                    counts[reader.channels[i.channel_id].topic] += len(i.records)
                return True

            skipped: list[dict] = []
            lost: dict[str, int] | None = None
            copied, whole = None, 0  # offset of the chunk just copied whole, chunks copied
            for at, rec in reader.records(skip_damaged=True):
                if rec is None:  # a damaged chunk: the message indexes after it say what it held
                    lost = {}
                    skipped.append({'offset': at, 'reason': st.damaged_chunks[-1][1],
                                    'topics': lost})
                elif not isinstance(rec, MessageIndex):
                    lost = None
                if isinstance(rec, Message) and at != copied:
                    if rec.channel_id not in ids:
                        register()
                    topic = reader.channels[rec.channel_id].topic
                    writer.write(topic, rec.data, rec.log_time, rec.publish_time)
                    counts[topic] += 1
                elif isinstance(rec, MessageIndex) and lost is not None and rec.records:
                    ch = reader.channels.get(rec.channel_id)
                    name = ch.topic if ch else f'channel {rec.channel_id}'
                    lost[name] = lost.get(name, 0) + len(rec.records)
                elif isinstance(rec, Chunk):
                    copied = at if copy(rec) else None
                    whole += copied is not None
            if not counts and not allow_empty:
                raise ValueError(f'{src}: nothing to recover: no complete message in the file'
                                 + (f' ({st.reason})' if st.reason else ''))
            register()
            writer.close()
            refuse_existing()
            os.replace(tmp, dst)
        except BaseException:
            with contextlib.suppress(Exception):  # the original error matters, not this one
                writer.close()
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            raise
        lost_total = dict(sum((Counter(s['topics']) for s in skipped), Counter()))
        return RecoverResult(
            src=src, dst=dst, messages=sum(counts.values()), topics=dict(counts),
            channels=len(writer.topics), chunks_read=st.chunks, chunks_copied=whole,
            source_size=st.file_size,
            source_complete=st.complete and not st.truncated and not skipped,
            source_truncated=st.truncated, stopped_at=st.stopped_at, reason=st.reason,
            skipped_chunks=skipped, skipped_messages=lost_total)
