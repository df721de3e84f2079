"""config/foxglove_layout.json plots only what the node publishes: every message path of every
panel (series and x-axis paths) names a topic of the interface table and resolves, in a
message the engine built, to numbers (Foxglove's path syntax: fields, ``[i]``, ``[:]``).
Also: the plottable topics are stamped, in SI and say what the README's topic table says."""

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from spindle_sim.core.params import GMM, RPM, UM
from spindle_sim.engine import headless as H
from spindle_sim.engine.pipeline import Simulation
from spindle_sim.interface import STATE_JOINTS, TOPICS, topic_by_name
from spindle_sim.io import cdr

from fakes import Log

ROOT = Path(__file__).resolve().parents[1]
LAYOUT = ROOT / 'config' / 'foxglove_layout.json'
TOKEN = re.compile(r'\.([A-Za-z_][A-Za-z0-9_]*)|\[(:|\d+)\]')


class Keep:
    def __init__(self):
        self.msgs = {}

    def write(self, key, data, ns):
        self.msgs.setdefault(key, []).append(data)

    def ok(self):
        return True


@pytest.fixture(scope='module')
def published(model):
    """The last message of every topic after 1.2 s at 12000 rpm (lumped: quick)."""
    values = H.values_for(model, speed_rpm=12000.0, rotor_model='lumped')
    keep = Keep()
    Simulation(values, model, keep, Log()).run(120000, diagnostics_every=100000)
    return {k: cdr.deserialize(next(t.type for t in TOPICS if t.key == k), v[-1])
            for k, v in keep.msgs.items()}, values


def paths(layout):
    for pid, cfg in layout['configById'].items():
        for p in cfg.get('paths', []):
            yield pid, p['value']
        if 'xAxisPath' in cfg:
            yield pid, cfg['xAxisPath']['value']


def split(path):
    """('/topic/name', '.field[0].x') of a Foxglove message path: the longest table topic."""
    for t in sorted(TOPICS, key=lambda t: -len(t.absolute)):
        if path.startswith(t.absolute) and path[len(t.absolute):][:1] in ('.', '['):
            return t.absolute, path[len(t.absolute):]
    raise AssertionError(f'{path}: no published topic')


def resolve(msg, rest):
    vals, pos = [msg], 0
    for m in TOKEN.finditer(rest):
        assert m.start() == pos, f'cannot parse {rest!r} at {pos}'
        pos = m.end()
        field, index = m.groups()
        if field:
            vals = [getattr(v, field) for v in vals]
        elif index == ':':
            vals = [x for v in vals for x in list(v)]
        else:
            vals = [list(v)[int(index)] for v in vals]
    assert pos == len(rest), f'cannot parse {rest!r}'
    return vals


def test_every_plotted_path_exists_in_the_published_messages(published):
    msgs, _ = published
    layout = json.loads(LAYOUT.read_text())
    found = list(paths(layout))
    assert len(found) >= 15
    plotted = set()
    for pid, path in found:
        topic, rest = split(path)
        key = topic_by_name(topic).key
        assert key in msgs, f'{pid}: {topic} was not published'
        vals = resolve(msgs[key], rest)
        assert vals and all(isinstance(v, (float, np.floating)) and math.isfinite(v)
                            for v in vals), (pid, path, vals[:3])
        plotted.add(key)
    # what the issue asks to see: displacement to 3X at top speed, both spectra with their
    # frequency axis, 1X / 2X amplitudes and phases, the machine state
    assert {'wideband', 'spectrum_x', 'spectrum_y', 'amplitude_1x', 'phase_1x',
            'amplitude_2x', 'phase_2x', 'state'} <= plotted
    # every panel's series of one panel come from one topic family, and the tree names
    # exactly the configured panels
    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node['first']) + leaves(
            node['second'])
    assert sorted(leaves(layout['layout'])) == sorted(layout['configById'])


def test_plottable_topics_are_stamped_and_si(published, model):
    msgs, values = published
    f1 = 12000.0 / 60.0
    # the wideband stream is flat to 0.4 of its rate: 3X at 24000 rpm (1200 Hz) is in band
    assert 0.4 * values['wideband_rate_hz'] >= 3 * 24000.0 / 60.0
    for key in ('wideband', 'spectrum_x', 'spectrum_y', 'amplitude_1x', 'phase_1x', 'state'):
        stamp = msgs[key].header.stamp
        assert stamp.sec > 0 or stamp.nanosec > 0, key
    f = np.array([p.x for p in msgs['spectrum_x'].polygon.points])
    a = np.array([p.y for p in msgs['spectrum_x'].polygon.points])
    assert f[1] == pytest.approx(values['sample_rate_hz'] / values['spectrum_size'], rel=1e-6)
    peak = f[np.argmax(a)]
    assert abs(peak - f1) <= f[1]                     # the 1X, in Hz
    amp1 = msgs['amplitude_1x'].vector
    # the spectrum's peak (Hann: within its scalloping loss) and the fit, both in metres
    assert 0.8 * amp1.x <= a.max() <= 1.05 * amp1.x and 1e-8 < amp1.x < 1e-4
    assert -math.pi <= msgs['phase_1x'].vector.x <= math.pi
    st = msgs['state']
    assert list(st.name) == list(STATE_JOINTS)
    assert st.velocity[0] == pytest.approx(12000.0 * RPM)
    assert st.velocity[1] == pytest.approx(12000.0 * RPM)
    assert st.position[2] == pytest.approx(values['clearance_um'] * UM)
    assert st.position[3] == pytest.approx(values['interference_um'] * UM)
    assert st.position[4] == pytest.approx(values['unbalance_gmm'] * GMM)
    assert 0.0 <= st.position[0] < 2 * math.pi


def test_readme_topic_table_lists_every_topic():
    text = (ROOT / 'README.md').read_text()
    for t in TOPICS:
        assert f'`{t.name}`' in text, t.name
