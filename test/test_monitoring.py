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
