"""The core is importable anywhere: it must not load rclpy, mcap, matplotlib or argparse; the
engine and the interface table no rclpy. Every module and subpackage is found by walking the
package (pkgutil), so a new one (core.flexible and below) is checked without a list to edit."""

import subprocess
import sys

from layout_rules import PACKAGE_DIR, banned_in_source, loaded_by, source_of, walk

CORE_BANNED = ('rclpy', 'mcap', 'matplotlib', 'argparse', 'rosbags')
ROS_BANNED = ('rclpy', 'matplotlib', 'sensor_msgs', 'std_msgs', 'rcl_interfaces')
# what the core may import of ours: itself only (layers point down)
ABOVE_CORE = tuple(f'spindle_sim.{p}' for p in ('engine', 'io', 'ros', 'cli', 'features'))


def test_the_walk_lists_every_core_module_and_subpackage():
    core = walk('spindle_sim.core')
    files = {p.relative_to(PACKAGE_DIR).with_suffix('').as_posix()
             for p in (PACKAGE_DIR / 'core').rglob('*.py')}
    assert 'spindle_sim.core.flexible' in core and 'spindle_sim.core.flexible.campbell' in core
    assert len(core) == len(files)                    # one name per file, __init__ included


def test_core_sources_import_no_rclpy_mcap_matplotlib_argparse_nor_a_layer_above():
    """In the source, anywhere (also inside functions)."""
    bad = {m: banned_in_source(source_of(m), m, CORE_BANNED, ABOVE_CORE)
           for m in walk('spindle_sim.core')}
    assert {m: b for m, b in bad.items() if b} == {}


def test_core_imports_no_rclpy():
    """At run time: importing every core module loads none of them (argparse: none of ours
    imports it; scipy loads it through numpy.testing)."""
    r = loaded_by(walk('spindle_sim.core'), CORE_BANNED)
    assert r['importers'] == []
    assert set(r['loaded_after']) <= {'argparse'}


def test_engine_and_interface_import_no_rclpy():
    """The engine the node drives runs anywhere: no rclpy, no ROS message packages."""
    mods = walk('spindle_sim.engine') + ['spindle_sim.interface']
    r = loaded_by(mods, ROS_BANNED)
    assert r['importers'] == [] and r['loaded_after'] == {}
    bad = {m: banned_in_source(source_of(m), m, ROS_BANNED) for m in mods}
    assert {m: b for m, b in bad.items() if b} == {}


def test_import_detector_can_fail():
    """The same probe sees rclpy when something imports it (so the tests above can fail)."""
    code = ('import sys, rclpy\n'
            'print([m for m in sys.modules if m.split(".")[0] == "rclpy"][:1])')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, check=True)
    assert 'rclpy' in out.stdout
    r = loaded_by(['spindle_sim.ros.types'], ('rclpy',))
    assert ('spindle_sim.ros.types', 'rclpy.qos') in r['importers']
    assert r['loaded_after'] == {'rclpy': 'spindle_sim.ros.types'}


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
