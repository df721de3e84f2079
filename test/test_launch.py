"""launch/spindle_sim.launch.py: its structure (ast, no launch needed), the LaunchDescription it
builds (only where launch_ros is installed) and its installation by setup.py."""

import ast
import importlib.util
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
LAUNCH = ROOT / 'launch' / 'spindle_sim.launch.py'
ARGS = ('params_file', 'namespace', 'log_level', 'speed_rpm', 'clearance_um',
        'interference_um', 'rotor_model', 'record_path')


def packaged_params() -> dict:
    with open(ROOT / 'config' / 'spindle_sim.yaml') as f:
        return yaml.safe_load(f)['/**']['ros__parameters']


def calls(tree, name):
    """Every call of ``name`` (as ``name(...)`` or ``x.name(...)``) in ``tree``."""
    def called(c):
        f = c.func
        return f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else ''
    return [c for c in ast.walk(tree) if isinstance(c, ast.Call) and called(c) == name]


def kw(call, name):
    return next((k.value for k in call.keywords if k.arg == name), None)


def load_launch_module():
    """The launch file as a module: it imports ``launch`` only inside
    generate_launch_description, so this works where launch is not installed."""
    spec = importlib.util.spec_from_file_location('spindle_sim_launch', LAUNCH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_launch_file_structure():
    tree = ast.parse(LAUNCH.read_text(), str(LAUNCH))
    funcs = [f.name for f in tree.body if isinstance(f, ast.FunctionDef)]
    assert 'generate_launch_description' in funcs and 'node_settings' in funcs
    # every argument declared with default '' (unset: not passed) and its description
    declared = calls(tree, 'DeclareLaunchArgument')
    assert len(declared) == 1 and ast.literal_eval(kw(declared[0], 'default_value')) == ''
    mod = load_launch_module()
    assert [a[0] for a in mod.ARGUMENTS] == list(ARGS)
    assert all(a[2].strip() for a in mod.ARGUMENTS)
    params = packaged_params()
    assert set(mod.PARAMETERS) <= set(params)
    for name, kind, _ in mod.ARGUMENTS:
        if name in mod.PARAMETERS:
            assert isinstance(params[name], kind), name
    # the node, by package, executable and name, with what node_settings says
    nodes = calls(tree, 'Node')
    assert len(nodes) == 1
    node = nodes[0]
    assert {k: ast.literal_eval(kw(node, k)) for k in ('package', 'executable', 'name')} == \
        {'package': 'spindle_sim', 'executable': 'spindle_node', 'name': 'spindle_sim'}
    assert any(k.arg is None and isinstance(k.value, ast.Call) and
               k.value.func.id == 'node_settings' for k in node.keywords)
    # the packaged params file, located through the ament index
    share = calls(tree, 'get_package_share_directory')
    assert [ast.literal_eval(c.args[0]) for c in share] == ['spindle_sim']
    join = next(c for c in calls(tree, 'join') if share[0] in c.args)
    assert [ast.literal_eval(a) for a in join.args[1:]] == ['config', 'spindle_sim.yaml']


def test_unset_arguments_are_not_passed():
    """What ros2 launch hands the node: nothing but the params file when no argument is given
    (so editing speed_rpm in the params file takes effect), the given ones after it."""
    mod = load_launch_module()
    unset = {name: '' for name in ARGS}
    s = mod.node_settings(unset, '/share/spindle_sim/config/spindle_sim.yaml')
    assert s == {'parameters': ['/share/spindle_sim/config/spindle_sim.yaml'],
                 'namespace': '', 'ros_arguments': []}
    s = mod.node_settings(dict(unset, params_file='/tmp/mine.yaml', speed_rpm='12000',
                               rotor_model='lumped', namespace='rig1', log_level='DEBUG'),
                          '/share/x.yaml')
    assert s['parameters'] == ['/tmp/mine.yaml', {'speed_rpm': 12000.0,
                                                   'rotor_model': 'lumped'}]
    assert isinstance(s['parameters'][1]['speed_rpm'], float)
    assert s['namespace'] == 'rig1' and s['ros_arguments'] == ['--log-level', 'debug']
    with pytest.raises(ValueError, match='speed_rpm'):
        mod.node_settings(dict(unset, speed_rpm='fast'), '/x.yaml')
    with pytest.raises(ValueError, match='log_level'):
        mod.node_settings(dict(unset, log_level='loud'), '/x.yaml')


def test_launch_description_builds(tmp_path, monkeypatch):
    pytest.importorskip('launch_ros')
    from launch import LaunchContext
    from launch.actions import DeclareLaunchArgument, OpaqueFunction
    # an ament prefix of our own that holds the package's share directory
    share = tmp_path / 'share'
    (share / 'ament_index' / 'resource_index' / 'packages').mkdir(parents=True)
    (share / 'ament_index' / 'resource_index' / 'packages' / 'spindle_sim').touch()
    (share / 'spindle_sim' / 'config').mkdir(parents=True)
    params_file = share / 'spindle_sim' / 'config' / 'spindle_sim.yaml'
    params_file.write_text((ROOT / 'config' / 'spindle_sim.yaml').read_text())
    monkeypatch.setenv('AMENT_PREFIX_PATH', str(tmp_path))
    mod = load_launch_module()
    seen = []
    monkeypatch.setattr('launch_ros.actions.Node', lambda **kw: seen.append(kw) or kw)
    ld = mod.generate_launch_description()
    args = {a.name: a for a in ld.get_launch_arguments()}
    assert sorted(args) == sorted(ARGS)
    assert sum(isinstance(e, DeclareLaunchArgument) for e in ld.entities) == len(ARGS)
    (setup,) = [e for e in ld.entities if isinstance(e, OpaqueFunction)]
    ctx = LaunchContext()
    ctx.launch_configurations.update({n: '' for n in ARGS}, speed_rpm='12000')
    setup.execute(ctx)
    (node_kw,) = seen
    assert (node_kw['package'], node_kw['executable'], node_kw['name']) == \
        ('spindle_sim', 'spindle_node', 'spindle_sim')
    assert node_kw['parameters'] == [str(params_file), {'speed_rpm': 12000.0}]


def test_setup_installs_the_launch_file(monkeypatch):
    from setuptools._distutils.core import run_setup
    monkeypatch.chdir(ROOT)
    dist = run_setup(str(ROOT / 'setup.py'), stop_after='init')
    files = {dest: list(srcs) for dest, srcs in dist.data_files}
    assert 'launch/spindle_sim.launch.py' in files.get('share/spindle_sim/launch', [])
    assert 'config/spindle_sim.yaml' in files.get('share/spindle_sim/config', [])
    for srcs in files.values():
        for s in srcs:
            assert (ROOT / s).is_file(), s
