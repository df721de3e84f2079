"""launch/spindle_sim.launch.py: its structure (ast, no launch needed), the LaunchDescription it
builds (only where launch_ros is installed) and its installation by setup.py."""

import ast
import importlib.util
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
LAUNCH = ROOT / 'launch' / 'spindle_sim.launch.py'
TYPES = {'speed_rpm': float, 'clearance_um': float, 'interference_um': float, 'record_path': str}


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


def test_launch_file_structure():
    tree = ast.parse(LAUNCH.read_text(), str(LAUNCH))
    funcs = [f.name for f in tree.body if isinstance(f, ast.FunctionDef)]
    assert 'generate_launch_description' in funcs
    # exactly the four arguments, each with a description and the params file's value
    declared = calls(tree, 'DeclareLaunchArgument')
    names = [ast.literal_eval(c.args[0] if c.args else kw(c, 'name')) for c in declared]
    assert sorted(names) == sorted(TYPES)
    params = packaged_params()
    for name, c in zip(names, declared):
        default = ast.literal_eval(kw(c, 'default_value'))
        assert isinstance(default, str)
        assert TYPES[name](default) == params[name], name
        if TYPES[name] is float:
            assert '.' in default, f'{name}: a double default must read as one ({default!r})'
        assert ast.literal_eval(kw(c, 'description')).strip(), name
    # the node, by package, executable and name
    nodes = calls(tree, 'Node')
    assert len(nodes) == 1
    node = nodes[0]
    assert {k: ast.literal_eval(kw(node, k)) for k in ('package', 'executable', 'name')} == \
        {'package': 'spindle_sim', 'executable': 'spindle_node', 'name': 'spindle_sim'}
    # the packaged params file, located through the ament index
    share = calls(tree, 'get_package_share_directory')
    assert [ast.literal_eval(c.args[0]) for c in share] == ['spindle_sim']
    join = next(c for c in calls(tree, 'join') if share[0] in c.args)
    assert [ast.literal_eval(a) for a in join.args[1:]] == ['config', 'spindle_sim.yaml']
    # parameters: the params file first, then the four overrides with their ROS types
    plist = kw(node, 'parameters')
    assert isinstance(plist, ast.List) and len(plist.elts) == 2
    first, overrides = plist.elts
    assigned = {t.id: a.value for a in ast.walk(tree) if isinstance(a, ast.Assign)
                for t in a.targets if isinstance(t, ast.Name)}
    assert isinstance(first, ast.Name) and assigned[first.id] is join
    assert isinstance(overrides, ast.Dict)
    got = {}
    for k, v in zip(overrides.keys, overrides.values):
        assert isinstance(v, ast.Call) and v.func.id == 'ParameterValue'
        lc = v.args[0]
        assert lc.func.id == 'LaunchConfiguration'
        got[ast.literal_eval(k)] = (ast.literal_eval(lc.args[0]), kw(v, 'value_type').id)
    assert got == {n: (n, t.__name__) for n, t in TYPES.items()}


def load_launch_module():
    spec = importlib.util.spec_from_file_location('spindle_sim_launch', LAUNCH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_launch_description_builds(tmp_path, monkeypatch):
    pytest.importorskip('launch_ros')
    from launch import LaunchContext
    from launch.actions import DeclareLaunchArgument
    from launch.utilities import perform_substitutions
    from launch_ros.actions import Node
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

    def recording_node(**kwargs):
        seen.append(kwargs)
        return Node(**kwargs)
    monkeypatch.setattr(mod, 'Node', recording_node)
    ld = mod.generate_launch_description()
    args = {a.name: a for a in ld.get_launch_arguments()}
    assert sorted(args) == sorted(TYPES)
    assert all(a.description for a in args.values())
    assert sum(isinstance(e, DeclareLaunchArgument) for e in ld.entities) == 4
    assert sum(isinstance(e, Node) for e in ld.entities) == 1
    (node_kw,) = seen
    assert (node_kw['package'], node_kw['executable'], node_kw['name']) == \
        ('spindle_sim', 'spindle_node', 'spindle_sim')
    first, overrides = node_kw['parameters']
    assert Path(first) == params_file
    params = packaged_params()
    # defaults: the params file's values, with their types; given values keep the types too
    ctx = LaunchContext()
    ctx.launch_configurations.update({n: perform_substitutions(ctx, a.default_value)
                                      for n, a in args.items()})
    assert {n: v.evaluate(ctx) for n, v in overrides.items()} == \
        {n: params[n] for n in TYPES}
    ctx.launch_configurations.update(speed_rpm='12000', clearance_um='6', record_path='')
    values = {n: v.evaluate(ctx) for n, v in overrides.items()}
    assert values['speed_rpm'] == 12000.0 and isinstance(values['speed_rpm'], float)
    assert isinstance(values['clearance_um'], float)
    assert values['record_path'] == ''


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
