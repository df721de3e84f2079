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
