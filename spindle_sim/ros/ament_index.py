"""``python -m spindle_sim.ros.ament_index PREFIX``: register an editable install in the ament
index of ``PREFIX`` (a venv), as ``colcon build`` would install the package.

``pip install -e .`` (what ``make setup`` does) installs neither setup.py's ``data_files`` nor
the executables in ``lib/spindle_sim/``, so ``ros2 pkg executables spindle_sim``, ``ros2 run``
and ``ros2 launch`` (with ``AMENT_PREFIX_PATH`` = the venv) would not find the package. This
links, under ``PREFIX``: ``share/ament_index/resource_index/packages/spindle_sim`` (the
marker), ``share/spindle_sim/{package.xml,config,launch}`` (the source tree's, so edits show)
and ``lib/spindle_sim/{spindle_node,spindle_replay}`` (the console scripts in ``bin/``).
No rclpy import: it runs right after the install.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

PACKAGE = 'spindle_sim'
EXECUTABLES = ('spindle_node', 'spindle_replay')
ROOT = Path(__file__).resolve().parents[2]


def _link(target: Path, link: Path) -> None:
    link.parent.mkdir(parents=True, exist_ok=True)
    if link.is_symlink() or link.is_file():
        link.unlink()
    elif link.exists():
        raise FileExistsError(f'{link} exists and is not a link: remove it first')
    link.symlink_to(target)


def register(prefix, root=ROOT) -> list:
    """Create the index entries under ``prefix``; returns the paths made."""
    prefix, root = Path(prefix).resolve(), Path(root).resolve()
    made = []
    marker = prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / PACKAGE
    marker.parent.mkdir(parents=True, exist_ok=True)
    marker.write_text('')
    made.append(marker)
    share = prefix / 'share' / PACKAGE
    for name in ('package.xml', 'config', 'launch'):
        _link(root / name, share / name)
        made.append(share / name)
    for exe in EXECUTABLES:
        script = prefix / 'bin' / exe
        if not script.exists():
            raise FileNotFoundError(f'{script} not found: install the package first '
                                    '(pip install -e .)')
        _link(script, prefix / 'lib' / PACKAGE / exe)
        made.append(prefix / 'lib' / PACKAGE / exe)
    return made


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    prefix = argv[0] if argv else os.environ.get('VIRTUAL_ENV') or sys.prefix
    try:
        made = register(prefix)
    except OSError as e:
        print(f'spindle_sim.ros.ament_index: error: {e}', file=sys.stderr)
        return 1
    print(f'spindle_sim.ros.ament_index: {PACKAGE} registered in {prefix} '
          f'({len(made)} entries; AMENT_PREFIX_PATH={prefix} finds it)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
