"""Scenarios: validation with line and field, the timeline at block boundaries, node and
``simulate --scenario`` giving the same samples and the same ground truth."""

import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from spindle_sim.engine import headless as H
from spindle_sim.engine.scenario import ScenarioError, ScenarioPlayer, parse_scenario

from bags import read_bag
from test_node import node_command, recorded, run_node, start, stop

GOOD = """\
name: check
duration_s: 2.0
parameters:
  speed_rpm: 9000.0
steps:
  - at_s: 0.105
    speed: {to_rpm: 10000.0, rate_rpm_s: 5000.0}
  - at_s: 0.3
    defect: {bearing: 7009C, location: outer, depth_um: 5.0, width_mm: 1.0, duration_s: 0.5}
  - at_s: 0.5
    unbalance: {add_gmm: 30.0}
  - at_s: 0.6
    drift: {parameter: clearance_um, rate_per_h: 3600.0, duration_s: 1.2}
"""


@pytest.fixture
def values(model):
    return H.values_for(model, interference_um=2.0)


def test_timeline(model, values):
    sc = parse_scenario(GOOD, model, values, 'good.yaml')
    assert sc.name == 'check' and sc.parameters == {'speed_rpm': 9000.0} and sc.n_steps == 4
    kinds = [a.kind for a in sc.actions]
    assert dict(sc.actions[0].fields)['speed_rpm'] == 9000.0
    assert kinds == ['start', 'speed', 'defect', 'unbalance', 'defect_end', 'drift', 'drift',
                     'drift']
    assert [a.time for a in sc.actions] == pytest.approx([0.0, 0.105, 0.3, 0.5, 0.8, 1.1, 1.6,
                                                          1.8])
    drift = [a for a in sc.actions if a.kind == 'drift']
    assert [a.changes['clearance_um'] for a in drift] == pytest.approx([4.5, 5.0, 5.2])
    assert sc.actions[3].changes == {'unbalance_gmm': 50.0}
    # block boundaries: 1000 samples per block at 100 kHz; 0.105 s -> the boundary at 0.11 s
    p = ScenarioPlayer(sc, 100000.0, 1000)
    assert p.boundary(0.105) == 11000 and p.boundary(0.3) == 30000
    assert [a.kind for _, a in p.take(1)] == ['start']
    assert p.samples_to_next(1) == 11000
    assert p.take(11000) == [] and [a.kind for _, a in p.take(11001)] == ['speed']


def test_times_in_order(model, values):
    sc = parse_scenario(GOOD, model, values)
    assert [a.time for a in sc.actions] == sorted(a.time for a in sc.actions)


BAD = [
    # (text, line, what the message names)
    ('name: x\nduration_s: 1\nsteps:\n  - at_s: 0.5\n    speed: {to_rpm: 30000.0}\n', 5,
     'steps[0].speed.to_rpm: speed_rpm=30000.0 is outside the allowed range 0 to 24000 rpm'),
    ('name: x\nduration_s: 1\nsteps:\n  - at_s: 0.5\n    speed: {to_rpm: 1000.0}\n'
     '  - at_s: 0.2\n    unbalance: {to_gmm: 3.0}\n', 6, 'steps[1].at_s'),
    ('name: x\nduration_s: 1\nsteps:\n  - at_s: 0.1\n    defect:\n      bearing: 7009C\n'
     '      location: outer\n      depth_um: -2.0\n', 8, 'steps[0].defect.depth_um'),
    ('name: x\nduration_s: 1\nsteps:\n  - at_s: 0.1\n    defect: {bearing: 6205, '
     'location: outer, depth_um: 2}\n', 5, '7009C'),
    ('name: x\nduration_s: 1\nspeed: 3\nsteps: []\n', 3, 'speed: unknown key'),
    ('name: x\nduration_s: 1\nparameters:\n  sample_rate_hz: 50000.0\nsteps: []\n', 4,
     'read-only'),
    ('name: x\nduration_s: 1\nparameters:\n  clearance_um: four\nsteps: []\n', 4,
     'a double parameter'),
    ('name: x\nduration_s: 100\nsteps:\n  - at_s: 1\n    drift: {parameter: clearance_um, '
     'rate_per_h: 3600.0, duration_s: 60}\n', 5, 'clearance_um=30.5'),
    ('name: x\nduration_s: 1\nsteps:\n  - at_s: 0.1\n    speed: {to_rpm: [1, 2}\n', 5,
     'not valid YAML'),
    ('name: x\nsteps: []\n', 1, 'duration_s: missing'),
]


@pytest.mark.parametrize('text,line,what', BAD)
def test_invalid_names_line_and_field(model, values, text, line, what):
    with pytest.raises(ScenarioError) as e:
        parse_scenario(text, model, values, 'bad.yaml')
    assert str(e.value).startswith(f'bad.yaml:{line}: '), str(e.value)
    assert what in str(e.value), str(e.value)


def test_node_refuses_invalid_scenario_before_start(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text(BAD[0][0])
    proc = run_node(node_command() + ['--ros-args', '-p', f'scenario_file:={bad}'], tmp_path)
    rc = proc.wait(timeout=60.0)
    err = (tmp_path / 'node.err').read_text()
    assert rc == 2, err
    assert f'{bad}:5: steps[0].speed.to_rpm' in err and 'Traceback' not in err, err


def test_simulate_refuses_invalid_scenario(tmp_path, capsys):
    from spindle_sim.cli import main
    bad = tmp_path / 'bad.yaml'
    bad.write_text(BAD[2][0])
    assert main(['simulate', '--scenario', str(bad), '--out', str(tmp_path / 'x.mcap')]) == 2
    assert f'{bad}:8: steps[0].defect.depth_um' in capsys.readouterr().err
    assert not (tmp_path / 'x.mcap').exists()


class Events(Node):
    """A ground-truth subscriber as docs/scenarios.md describes it: reliable, transient local,
    keep last 100, so that it gets the history published before it matched (the start event
    comes at once; a volatile subscriber gets only what follows its match)."""

    def __init__(self, ctx):
        super().__init__('events_listener', context=ctx)
        self.got = []
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.create_subscription(DiagnosticArray, '/scenario/events', self.got.append, qos)


SHORT = """\
name: identical
duration_s: 0.6
steps:
  - at_s: 0.1
    defect: {bearing: 7008C, location: inner, depth_um: 8.0, width_mm: 0.8, slip_percent: 2}
  - at_s: 0.25
    speed: {to_rpm: 9500.0, rate_rpm_s: 4000.0}
  - at_s: 0.4
    unbalance: {to_gmm: 40.0}
"""


def test_node_and_simulate_scenario_identical(ctx, tmp_path):
    from spindle_sim.cli import main
    sc = tmp_path / 'identical.yaml'
    sc.write_text(SHORT)
    path = tmp_path / 'node.mcap'
    over = {'real_time_factor': 0.0, 'record_path': str(path), 'speed_rpm': 9000.0,
            'scenario_file': str(sc)}
    node, lis, ex = start(ctx, over, listener=False)
    events = Events(ctx)                      # joins after the start: transient local
    ex.add_node(events)
    try:
        end = time.monotonic() + 90.0
        while node.engine.stats['published_index'] < 60000 and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        end = time.monotonic() + 10.0
        while len(events.got) < 4 and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        status = node.engine.report()[2]
    finally:
        stop(node, None, ex)
        events.destroy_node()
    d = dict(status)
    assert d['scenario'] == 'identical' and d['scenario_step'].startswith('3/3 unbalance')
    assert d['bearing_defects'] == 'inner@rear'
    msgs = [m.status[0] for m in events.got]
    assert [dict((kv.key, kv.value) for kv in s.values)['kind'] for s in msgs] == [
        'start', 'defect', 'speed', 'unbalance']
    stamps = [m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec for m in events.got]
    assert stamps == [0, 100_000_000, 250_000_000, 400_000_000]
    head = tmp_path / 'headless.mcap'
    assert main(['simulate', '--speed-rpm', '9000', '--clearance-um', '4', '--interference-um',
                 '2', '--scenario', str(sc), '--out', str(head), '--json']) == 0
    ns_a, xy_a, other_a = recorded(path)
    ns_b, xy_b, other_b = recorded(head)
    n = min(ns_a.size, ns_b.size)
    assert n >= 60000
    assert np.array_equal(ns_a[:n], ns_b[:n])
    assert np.array_equal(xy_a[:, :n], xy_b[:, :n])      # bit for bit
    ev_a = [(t, m.status[0].message) for t, m in other_a['/scenario/events']]
    ev_b = [(t, m.status[0].message) for t, m in other_b['/scenario/events']]
    assert ev_a == ev_b and len(ev_a) == 4
    # /diagnostics of the recording names the scenario and its step
    diag = {kv.key: kv.value for kv in other_b['/diagnostics'][-1][1].status[0].values}
    assert diag['scenario'] == 'identical' and diag['scenario_step'].startswith('3/3 unbalance')
    # the defect shows: the samples differ from a run without it from 0.1 s on
    plain = tmp_path / 'plain.mcap'
    assert main(['simulate', '--speed-rpm', '9000', '--clearance-um', '4', '--interference-um',
                 '2', '--duration-s', '0.2', '--out', str(plain), '--json']) == 0
    ns_c, xy_c, other_c = recorded(plain)
    assert '/scenario/events' not in read_bag(plain).types
    assert np.array_equal(xy_c[:, :10000], xy_b[:, :10000])
    assert not np.array_equal(xy_c[:, 10000:20000], xy_b[:, 10000:20000])
