"""``spindle-sim mcap-recover IN OUT``: the command line of :func:`spindle_sim.io.recover.recover`.

It never replaces an existing OUT without ``--force``, and writes nothing (exit 1) when there is
nothing to recover; any unusable input or output is exit 1 with one line naming the file.
"""

from __future__ import annotations

import sys

from ...cli.flags import json_arg


def add_parsers(sub, prog: str) -> None:
    from ...cli.output import version_text
    p = sub.add_parser('mcap-recover', help='rewrite a truncated or damaged MCAP into a complete '
                                            'one',
                       description='Rewrite an unfinished or cut-off MCAP recording (e.g. the '
                                   'recorder was killed) into a complete, indexed one holding '
                                   'every complete message; damaged chunks are skipped and '
                                   'reported.')
    p.add_argument('input', metavar='IN', help='the damaged .mcap file (left untouched)')
    p.add_argument('output', metavar='OUT', help='the repaired .mcap file to write')
    p.add_argument('--force', action='store_true', help='replace OUT if it exists')
    p.add_argument('--compression', choices=('lz4', 'none', 'zstd'), default='none',
                   help='chunk compression of the output (default: none, as rosbag2)')
    json_arg(p)
    p.add_argument('--version', action='version', version=version_text(f'{prog} mcap-recover'),
                   help='print the version and exit')
    p.set_defaults(func=cmd_recover)


def cmd_recover(args) -> int:
    """0 on success; 1 if the input or output is unusable, nothing could be recovered, or OUT
    exists (without ``--force``)."""
    from ...cli.output import error_text, print_json
    from ...io.recover import recover
    try:
        res = recover(args.input, args.output, compression=args.compression,
                      overwrite=args.force, allow_empty=False)
    except (ValueError, OSError) as exc:  # McapFormatError, RecordingError among them
        print(f'spindle-sim mcap-recover: error: {error_text(exc)}', file=sys.stderr)
        return 1
    if args.json:
        print_json(res.as_dict(), indent=2, sort_keys=True)
        return 0
    state = ('complete' if not res.source_truncated else
             f'cut off at byte {res.stopped_at} of {res.source_size} ({res.reason})')
    print(f'{res.src}: {state}')
    for s in res.skipped_chunks:
        lost = ', '.join(f'{t} {n}' for t, n in sorted(s['topics'].items())) or 'unknown'
        print(f'  skipped the damaged chunk at byte {s["offset"]} ({s["reason"]}), '
              f'messages lost: {lost}')
    print(f'{res.dst}: {res.messages} messages on {res.channels} topics, '
          f'{res.chunks_copied} of {res.chunks_read} chunks copied whole')
    for topic, n in sorted(res.topics.items()):
        print(f'  {topic}: {n}')
    return 0
