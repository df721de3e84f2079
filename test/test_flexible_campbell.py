"""spindle-sim campbell: strict JSON, crossings that are crossings, the PNG."""

import json

import numpy as np

from spindle_sim.cli import main
from spindle_sim.core.flexible.campbell import critical_speeds


def test_critical_speeds_are_where_a_line_crosses_1x_and_2x():
    speeds = np.array([0.0, 6000.0, 12000.0])
    fwd = np.array([[150.0], [150.0], [150.0]])          # 1X at 9000 rpm, 2X at 4500 rpm
    crit = critical_speeds(speeds, fwd, np.full((3, 1), np.nan))
    assert [round(c['speed_rpm']) for c in crit] == [4500, 9000]
    assert [c['order'] for c in crit] == [2.0, 1.0]


def test_campbell_cli_flexible_json_and_png(tmp_path, capsys):
    png = tmp_path / 'c.png'
    assert main(['campbell', '--rotor', 'flexible', '--speed-rpm', '4000', '20000', '5',
                 '--json', '--output', str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out['rotor'] == 'flexible' and len(out['forward_hz']) == 5
    for c in out['critical']:
        assert 4000 <= c['speed_rpm'] <= 20000
        assert abs(c['frequency_hz'] - c['order'] * c['speed_rpm'] / 60) < 1e-6
    assert png.stat().st_size > 1000


def test_campbell_cli_refuses_a_bad_grid(capsys):
    assert main(['campbell', '--speed-rpm', '1000', '2000', '1.5']) == 2
    assert 'speed count' in capsys.readouterr().err


def test_fig22_one_row_per_speed_at_the_shaft_end(tmp_path, capsys):
    import json

    from spindle_sim.cli import main
    png = tmp_path / 'f22.png'
    assert main(['fig22', '--speed-rpm', '3000', '9000', '3', '--duration-s', '0.12',
                 '--transient-s', '0.06', '--json', '--output', str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    rows = out['speeds']
    assert [r['speed_rpm'] for r in rows] == [3000.0, 6000.0, 9000.0]
    assert all(r['probe_station'] == 'shaft_end' and r['divergences'] == 0 for r in rows)
    amp = [r['zero_peak_x_um'] for r in rows]
    assert 0 < amp[0] < amp[2]                        # unbalance response grows with speed
    for r in rows:                  # 0-peak about the mean: at least the 1X, at most the p-p
        for a in 'xy':
            assert r[f'amplitude_1x_{a}_um'] * 0.99 <= r[f'zero_peak_{a}_um'] <= r[f'p2p_{a}_um']
            assert r[f'p2p_{a}_um'] <= 2 * r[f'zero_peak_{a}_um'] + 1e-9
            assert r[f'max_abs_{a}_um'] >= 0.5 * r[f'p2p_{a}_um'] - 1e-9
    assert png.stat().st_size > 10000
    assert main(['fig22', '--speed-rpm', '0', '9000', '3']) == 2
