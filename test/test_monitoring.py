"""The analyses a monitoring engineer runs: envelope spectrum of a defect scenario, shipped
scenarios valid."""

import json
from pathlib import Path

import pytest

from spindle_sim.cli import main
from spindle_sim.engine import headless as H
from spindle_sim.engine.scenario import load_scenario

SCENARIOS = sorted((Path(__file__).resolve().parents[1] / 'config' / 'scenarios').glob('*.yaml'))

DEFECT = """\
name: envelope-{what}
duration_s: 1.3
parameters:
  speed_rpm: 12000.0
steps:
{steps}
"""
STEP = """  - at_s: 0.2
    defect: {bearing: 7009C, location: outer, depth_um: 5.0, width_mm: 1.0}
"""


def _envelope(tmp_path, capsys, with_defect):
    sc = tmp_path / f'{with_defect}.yaml'
    sc.write_text(DEFECT.format(what=with_defect, steps=STEP if with_defect else '  []')
                  .replace('steps:\n  []', 'steps: []'))
    run = tmp_path / f'{with_defect}.mcap'
    assert main(['simulate', '--speed-rpm', '12000', '--clearance-um', '4', '--interference-um',
                 '2', '--scenario', str(sc), '--out', str(run)]) == 0
    capsys.readouterr()
    png = tmp_path / 'env.png'
    assert main(['analyze', str(run), '--envelope', '--t-start-s', '0.3', '--json',
                 '--output', str(png)]) == 0
    out = json.loads(capsys.readouterr().out)['files'][0]
    assert png.stat().st_size > 10000
    return out


def test_outer_race_defect_shows_bpfo_and_harmonics(tmp_path, capsys):
    out = _envelope(tmp_path, capsys, True)
    bpfo = out['defect_frequencies_hz']['BPFO 7009C']
    found = {m['harmonic']: m for m in out['matches'] if m['name'] == 'BPFO 7009C'}
    assert {1, 2} <= set(found), out['matches']
    for k, m in found.items():
        assert abs(m['found_hz'] - k * bpfo) <= 0.01 * k * bpfo
    assert out['matches'][0]['name'] == 'BPFO 7009C'          # the strongest match named
    # and without the defect: no line at BPFO
    clean = _envelope(tmp_path, capsys, False)
    assert not [m for m in clean['matches'] if m['name'].startswith('BPFO 7009C')]
    ref = {(m['name'], m['harmonic']): m['height_db'] for m in clean['checked']}
    assert ref[('BPFO 7009C', 1)] < found[1]['height_db'] - 15


@pytest.mark.parametrize('path', SCENARIOS, ids=lambda p: p.name)
def test_shipped_scenarios_valid(model, path):
    values = H.values_for(model, interference_um=2.0)
    sc = load_scenario(path, model, values)
    assert sc.actions[0].kind == 'start' and sc.n_steps >= 1
    assert max(a.time for a in sc.actions) <= sc.duration_s


def test_shipped_scenario_set():
    names = {p.name for p in SCENARIOS}
    assert {'runup_20000rpm.yaml', 'clearance_drift_10000rpm.yaml',
            'outer_race_defect_12000rpm.yaml'} <= names


RUNUP = """\
name: runup-check
duration_s: 5.8
parameters:
  speed_rpm: 12800.0
  unbalance_gmm: 0.5
steps:
  - at_s: 0.2
    speed: {to_rpm: 15000.0, rate_rpm_s: 400.0}
"""


def test_runup_finds_the_campbell_1x_crossing(tmp_path, capsys, model):
    """A run-up through the flexible rotor's 1X crossing (Campbell, linearised about the rest)
    in the linear regime (0.5 g mm: the rings stay in their bore contact): the order tracking's
    1X peak is within 2 % of it, printed as calibrate --critical-speeds-rpm ranges."""
    import re

    import numpy as np

    from spindle_sim.core.flexible.campbell import campbell
    from spindle_sim.core.rotor import rotor_model
    sc = tmp_path / 'runup.yaml'
    sc.write_text(RUNUP)
    run = tmp_path / 'runup.mcap'
    assert main(['simulate', '--speed-rpm', '12800', '--clearance-um', '4', '--interference-um',
                 '2', '--ideal-vibrometer', '--scenario', str(sc), '--out', str(run)]) == 0
    capsys.readouterr()
    bode, wf = tmp_path / 'bode.png', tmp_path / 'wf.png'
    assert main(['analyze', str(run), '--runup', '--json', '--output', str(bode),
                 '--waterfall', str(wf)]) == 0
    out = json.loads(capsys.readouterr().out)['files'][0]
    assert bode.stat().st_size > 10000 and wf.stat().st_size > 10000
    assert out['direction'] == 'run-up' and out['speed_range_rpm'] == [12800.0, 15000.0]
    crossings = [c['speed_rpm'] for c in campbell(rotor_model('flexible', model), model,
                                                  np.linspace(12000, 16000, 17), 4.0,
                                                  2.0)['critical'] if c['order'] == 1.0]
    assert len(crossings) == 1 and 12800 < crossings[0] < 15000
    found = out['critical_speeds']
    assert len(found) == 1
    assert found[0]['speed_rpm'] == pytest.approx(crossings[0], rel=0.02)
    assert found[0]['lo_rpm'] < crossings[0] < found[0]['hi_rpm']
    assert 60 < found[0]['phase_change_deg'] < 150          # through the resonance
    assert re.fullmatch(r'\d+-\d+( \d+-\d+)*', out['critical_speeds_rpm'])
    assert main(['analyze', str(run), '--runup']) == 0
    assert f'--critical-speeds-rpm {out["critical_speeds_rpm"]}' in capsys.readouterr().out


def test_runup_needs_the_speed_profile(tmp_path, capsys):
    plain = tmp_path / 'plain.mcap'
    assert main(['simulate', '--duration-s', '0.2', '--out', str(plain)]) == 0
    capsys.readouterr()
    assert main(['analyze', str(plain), '--runup']) == 2
    assert 'scenario/events' in capsys.readouterr().err
