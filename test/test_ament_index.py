"""The editable install registered in the ament index (what ``ros2 pkg executables`` and
``ros2 run`` look up): ``python -m spindle_sim.ros.ament_index PREFIX``, as ``make setup`` runs."""

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_register_makes_the_package_and_its_executables_findable(tmp_path):
    (tmp_path / 'bin').mkdir()
    for exe in ('spindle_node', 'spindle_replay'):
        script = tmp_path / 'bin' / exe
        script.write_text('#!/bin/sh\necho ran\n')
        script.chmod(0o755)
    out = subprocess.run([sys.executable, '-m', 'spindle_sim.ros.ament_index', str(tmp_path)],
                         capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    code = ('from ament_index_python.packages import get_package_prefix, '
            'get_package_share_directory as share\n'
            'import os\n'
            'print(get_package_prefix("spindle_sim"))\n'
            'print(sorted(os.listdir(os.path.join(share("spindle_sim"), "config"))))\n')
    env = dict(os.environ, AMENT_PREFIX_PATH=str(tmp_path))
    got = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, env=env)
    assert got.returncode == 0, got.stderr
    prefix, config = got.stdout.splitlines()[-2:]
    assert Path(prefix) == tmp_path.resolve()
    assert 'spindle_sim.yaml' in config
    # where ros2 run / ros2 pkg executables look: PREFIX/lib/PKG/, executable files
    lib = tmp_path / 'lib' / 'spindle_sim'
    assert sorted(os.listdir(lib)) == ['spindle_node', 'spindle_replay']
    assert subprocess.run([str(lib / 'spindle_node')], capture_output=True,
                          text=True).stdout == 'ran\n'
    # idempotent (make setup again)
    again = subprocess.run([sys.executable, '-m', 'spindle_sim.ros.ament_index', str(tmp_path)],
                           capture_output=True, text=True, cwd=ROOT)
    assert again.returncode == 0, again.stderr
