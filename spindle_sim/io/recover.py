"""Repair an unfinished MCAP recording (writer killed, disk full, copy cut short).

:func:`recover` reads every complete message of the source (scanning it when it has no usable
summary) and writes them, with the source's schemas and channel metadata verbatim, to a new,
complete, indexed file with a fresh ``rosbag2`` metadata record. The source is never modified;
the output appears under its name only once it is complete (written beside it, then renamed).

``mcap_recover_main(argv)`` is the command line (``spindle-sim mcap-recover IN OUT [--json]``).
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings
from dataclasses import asdict, dataclass, field

from .mcap_reader import BagReader, McapFormatError, TruncatedMcapWarning
from .mcap_writer import COMPRESSIONS, DEFAULT_CHUNK_SIZE, BagWriter, RecordingError

__all__ = ['RecoverResult', 'mcap_recover_main', 'recover']


@dataclass(frozen=True)
class RecoverResult:
    """What :func:`recover` found and wrote."""

    src: str
    dst: str
    messages: int
    topics: dict[str, int] = field(default_factory=dict)  # topic -> messages written
    channels: int = 0
    chunks_read: int = 0
    source_size: int = 0
    source_complete: bool = False
    source_truncated: bool = False
    stopped_at: int | None = None  # byte offset in the source where reading stopped
    reason: str = ''

    def as_dict(self) -> dict:
        return asdict(self)


def _same_file(a: str, b: str) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.realpath(a) == os.path.realpath(b)


def recover(src: str | os.PathLike, dst: str | os.PathLike, *, compression: str = 'none',
            chunk_size: int = DEFAULT_CHUNK_SIZE) -> RecoverResult:
    """Rewrite ``src`` (complete or not) into a complete MCAP at ``dst``; returns the counts.

    Raises :class:`~spindle_sim.io.mcap_reader.McapFormatError` (ValueError) for input that is
    not a ROS 2 MCAP file and :class:`~spindle_sim.io.mcap_writer.RecordingError` (OSError) if
    ``dst`` cannot be written.
    """
    src, dst = os.fspath(src), os.fspath(dst)
    if _same_file(src, dst):
        raise ValueError(f'{dst}: the output must not be the input file')
    if compression not in COMPRESSIONS:
        raise ValueError(f'compression {compression!r} is not one of {", ".join(COMPRESSIONS)}')
    tmp = os.path.join(os.path.dirname(os.path.abspath(dst)),
                       f'.{os.path.basename(dst)}.recovering-{os.getpid()}')
    with BagReader(src) as reader:
        distro, custom = 'jazzy', None
        meta = None
        try:
            meta = reader.bag_metadata()
        except Exception:  # a damaged metadata record must not stop a recovery
            meta = None
        if isinstance(meta, dict):
            distro = str(meta.get('ros_distro') or distro)
            if isinstance(meta.get('custom_data'), dict):
                custom = {str(k): str(v) for k, v in meta['custom_data'].items()}
        writer = BagWriter(tmp, compression=compression, chunk_size=chunk_size, fsync=True,
                           ros_distro=distro, custom_data=custom,
                           metadata_file_name=os.path.basename(dst))
        try:
            mapped: dict[int, str] = {}

            def channel(cid: int) -> str:
                topic = mapped.get(cid)
                if topic is None:
                    ch = reader.channels[cid]
                    if ch.topic not in writer.topics:
                        schema = reader.schemas[ch.schema_id]
                        writer.add_channel_raw(ch.topic, schema.name, schema.encoding,
                                               schema.data, ch.message_encoding, ch.metadata)
                    topic = mapped[cid] = ch.topic
                return topic

            counts: dict[str, int] = {}
            with warnings.catch_warnings():
                warnings.simplefilter('ignore', TruncatedMcapWarning)
                for m in reader.messages(raw=True):
                    topic = channel(m.channel_id)
                    writer.write(topic, m.data, m.log_time, m.publish_time)
                    counts[topic] = counts.get(topic, 0) + 1
            for cid in sorted(reader.channels):
                channel(cid)
            writer.close()
            os.replace(tmp, dst)
        except BaseException:
            try:
                writer.close()
            except Exception:  # the original error matters, not this one
                pass
            try:
                os.unlink(tmp)
            except OSError:
                pass
            raise
        st = reader.status
        return RecoverResult(
            src=src, dst=dst, messages=sum(counts.values()), topics=counts,
            channels=len(writer.topics), chunks_read=st.chunks, source_size=st.file_size,
            source_complete=st.complete and not st.truncated, source_truncated=st.truncated,
            stopped_at=st.stopped_at, reason=st.reason)


def _parser(prog: str = 'spindle-sim mcap-recover') -> argparse.ArgumentParser:
    from ..clitools import version_text
    p = argparse.ArgumentParser(
        prog=prog,
        description='Rewrite an unfinished or cut-off MCAP recording (e.g. the recorder was '
                    'killed) into a complete, indexed one holding every complete message.')
    p.add_argument('input', metavar='IN', help='the damaged .mcap file (left untouched)')
    p.add_argument('output', metavar='OUT', help='the repaired .mcap file to write')
    p.add_argument('--compression', choices=sorted(COMPRESSIONS), default='none',
                   help='chunk compression of the output (default: none, as rosbag2)')
    p.add_argument('--json', action='store_true',
                   help='print a JSON summary on stdout (strict JSON: NaN and inf as null)')
    p.add_argument('--version', action='version', version=version_text(prog),
                   help='print the version and exit')
    return p


def mcap_recover_main(argv: list[str] | None = None,
                      prog: str = 'spindle-sim mcap-recover') -> int:
    """Command line of :func:`recover`; 0 on success, 1 if the input or output is unusable."""
    from ..clitools import error_text, print_json
    args = _parser(prog).parse_args(argv)
    try:
        res = recover(args.input, args.output, compression=args.compression)
    except (McapFormatError, RecordingError, ValueError, OSError) as exc:
        print(f'{prog}: error: {error_text(exc)}', file=sys.stderr)
        return 1
    if args.json:
        print_json(res.as_dict(), indent=2, sort_keys=True)
    else:
        state = ('complete' if res.source_complete else
                 f'cut off at byte {res.stopped_at} of {res.source_size} ({res.reason})')
        print(f'{res.src}: {state}')
        print(f'{res.dst}: {res.messages} messages on {res.channels} topics')
        for topic, n in sorted(res.topics.items()):
            print(f'  {topic}: {n}')
    return 0


if __name__ == '__main__':
    sys.exit(mcap_recover_main())
