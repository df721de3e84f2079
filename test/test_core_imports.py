"""The core is importable anywhere: it must not load rclpy, mcap or matplotlib."""

import subprocess
import sys


CORE = ('params', 'clearance', 'interference', 'stiffness', 'paper_fit', 'rotor', 'lumped',
        'dynamics', 'analysis', 'signals', 'vibrometer')
ENGINE = ('settings', 'integrator', 'worker', 'measurement', 'diagnostics', 'messages',
          'pipeline', 'sinks', 'headless')


def _loaded(modules, banned):
    code = (f'import sys, {", ".join(modules)}\n'
            'bad = [m for m in sys.modules if m.split(".")[0] in '
            f'{tuple(banned)!r}]\n'
            'print(",".join(bad))')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, check=True)
    return out.stdout.strip()


def test_core_imports_no_rclpy():
    assert _loaded([f'spindle_sim.core.{m}' for m in CORE] + ['spindle_sim.core.rotor'],
                   ('rclpy', 'mcap', 'matplotlib', 'rosbags')) == ''


def test_engine_and_interface_import_no_rclpy():
    """The engine the node drives runs anywhere: no rclpy, no ROS message packages."""
    assert _loaded([f'spindle_sim.engine.{m}' for m in ENGINE] + ['spindle_sim.interface'],
                   ('rclpy', 'matplotlib', 'sensor_msgs', 'std_msgs', 'rcl_interfaces')) == ''


def test_import_detector_can_fail():
    """The same probe sees rclpy when something imports it (so the test above can fail)."""
    code = ('import sys, rclpy\n'
            'print([m for m in sys.modules if m.split(".")[0] == "rclpy"][:1])')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, check=True)
    assert 'rclpy' in out.stdout


def test_io_names_load_on_first_use():
    """spindle_sim.io's names resolve to their modules' objects, imported on first use: the
    columns writer alone (simulate --data) loads neither rosbags nor mcap."""
    code = ('import sys\n'
            'import spindle_sim.io, spindle_sim.io.columns\n'
            'early = [m for m in sys.modules if m.split(".")[0] in ("rosbags", "mcap")]\n'
            'from spindle_sim.io.recover import recover as first\n'   # the submodule first
            'assert spindle_sim.io.recover is first, spindle_sim.io.recover\n'
            'from spindle_sim.io import BagWriter, encode, iter_messages, recover, type_hash\n'
            'from spindle_sim.io import mcap_writer, cdr, mcap_reader, msgdefs\n'
            'rec_mod = sys.modules["spindle_sim.io.recover"]\n'
            'assert BagWriter is mcap_writer.BagWriter and encode is cdr.encode\n'
            'assert iter_messages is mcap_reader.iter_messages\n'
            'assert type_hash is msgdefs.type_hash and recover is rec_mod.recover\n'
            'assert set(spindle_sim.io.__all__) <= set(dir(spindle_sim.io))\n'
            'for name in spindle_sim.io.__all__:\n'
            '    getattr(spindle_sim.io, name)\n'
            'try:\n'
            '    spindle_sim.io.no_such_name\n'
            'except AttributeError:\n'
            '    pass\n'
            'else:\n'
            '    raise AssertionError("no AttributeError")\n'
            'print(",".join(early))')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ''
