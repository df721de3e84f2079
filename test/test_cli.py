"""The spindle-sim command line: --help, --json, PNG and data outputs, errors."""

import json
import subprocess
import sys

import numpy as np
import pytest

from spindle_sim.cli import main
from spindle_sim.core.rotor import rotor_model

COMMANDS = ('stiffness', 'simulate', 'spectrum', 'orbit', 'poincare', 'bifurcation', 'fitmap',
            'figures', 'mcap-recover', 'fit-design', 'analyze', 'compare', 'calibrate',
            'campbell', 'fig22')


def run_json(capsys, *argv):
    assert main(list(argv) + ['--json']) == 0
    return json.loads(capsys.readouterr().out)


@pytest.mark.parametrize('cmd', COMMANDS)
def test_help(cmd, capsys):
    with pytest.raises(SystemExit) as e:
        main([cmd, '--help'])
    assert e.value.code == 0
    assert '--json' in capsys.readouterr().out


def test_stiffness_example_from_the_issue(capsys):
    out = run_json(capsys, 'stiffness', '--bearing', '7009C', '--speed-rpm', '10000',
                   '--clearance-um', '0', '10', '--interference-um', '2', '20')
    outer = {r['clearance_um']: r['stiffness_n_per_m'] for r in out['outer_ring']}
    inner = {r['interference_um']: r['stiffness_n_per_m'] for r in out['inner_ring']}
    assert outer[0.0] == pytest.approx(161.91e6, rel=0.03)
    assert outer[10.0] == pytest.approx(64.87e6, rel=0.03)
    assert inner[2.0] == pytest.approx(222.3e6, rel=0.03)
    assert inner[20.0] == pytest.approx(245.14e6, rel=0.03)
    assert {r['bearing'] for r in out['outer_ring']} == {'7009C'}
    assert all(r['speed_rpm'] == 10000 for r in out['inner_ring'])


def test_stiffness_png(tmp_path, capsys):
    png = tmp_path / 'k.png'
    assert main(['stiffness', '--speed-rpm', '0', '10000', '--clearance-um', '0', '5', '10',
                 '--interference-um', '2', '20', '--output', str(png)]) == 0
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert 'wrote' in capsys.readouterr().out


def test_bad_input_names_parameter(capsys):
    assert main(['stiffness', '--clearance-um', '-3']) == 2
    err = capsys.readouterr().err
    assert 'clearance_um=-3' in err and 'allowed range 0 to 30 um' in err
    assert main(['spectrum', '--speed-rpm', '99999']) == 2
    assert 'speed_rpm=99999' in capsys.readouterr().err
    assert main(['stiffness', '--bearing', '6205']) == 2
    assert "bearing='6205'" in capsys.readouterr().err


def test_spectrum_example_from_the_issue(capsys, tmp_path):
    out = run_json(capsys, 'spectrum', '--speed-rpm', '10000', '--clearance-um', '4',
                   '--interference-um', '10', '--duration-s', '0.5', '--data',
                   str(tmp_path / 's.npz'), '--output', str(tmp_path / 's.png'))
    assert out['rotation_frequency_hz'] == pytest.approx(166.667, rel=1e-5)
    assert out['peak_x']['frequency_hz'] == pytest.approx(166.667, abs=out['resolution_hz'])
    assert out['harmonics_x_um']['1X'] > 0 and out['harmonics_y_um']['2X'] > 0
    d = np.load(tmp_path / 's.npz')
    assert set(d.files) == {'f_hz', 'amp_x_m', 'amp_y_m'}


def test_simulate_csv_and_summary(capsys, tmp_path):
    csv = tmp_path / 'run.csv'
    out = run_json(capsys, 'simulate', '--speed-rpm', '6000', '--duration-s', '0.05',
                   '--transient-s', '0.01', '--data', str(csv))
    rows = np.loadtxt(csv, delimiter=',', skiprows=1)
    assert out['rotor_model'] == 'flexible' and out['probe_station'] == 'shaft_end'
    assert rows.shape == (5000, 1 + rotor_model('flexible').n_dof)   # t, every position
    assert np.allclose(np.diff(rows[:, 0]), 1e-5)
    assert out['p2p_x_um'] == pytest.approx((rows[1000:, 1].max() - rows[1000:, 1].min()) * 1e6,
                                            rel=1e-6)


def test_orbit_and_poincare(capsys, tmp_path):
    out = run_json(capsys, 'orbit', '--speed-rpm', '4000', '--duration-s', '0.2',
                   '--output', str(tmp_path / 'o.png'))
    assert out['range_um'] > 0
    out = run_json(capsys, 'poincare', '--speed-rpm', '5000', '--revs', '80',
                   '--transient-revs', '50', '--output', str(tmp_path / 'p.png'))
    assert out['motion'] == 'period-1' and len(out['points_um']) == 30


def test_figure_labels_name_the_probe_of_the_rotor(tmp_path):
    """The figures' curves are labelled by the probe's coordinates: x_r, y_r on the lumped
    rotor, the probe station's on the flexible one (not the lumped rotor centre's)."""
    from spindle_sim.core.params import load_model
    from spindle_sim.features.figures.compute import FigureSet
    model = load_model()
    lumped = FigureSet(model, tmp_path, rotor='lumped')
    flexible = FigureSet(model, tmp_path, rotor='flexible')
    assert (lumped.xl, lumped.yl) == ('x_r', 'y_r')
    assert (flexible.xl, flexible.yl) == ('x_shaft_end', 'y_shaft_end')
    assert flexible.jy == flexible.rotor.dof_names.index('y_shaft_end')

def test_bifurcation_and_fitmap_small(capsys, tmp_path):
    out = run_json(capsys, 'bifurcation', '--speed-min-rpm', '4000', '--speed-max-rpm', '6000',
                   '--speeds', '3', '--revs', '60', '--transient-revs', '30', '--no-progress',
                   '--data', str(tmp_path / 'b.csv'), '--output', str(tmp_path / 'b.png'))
    assert [r['speed_rpm'] for r in out['speeds']] == [4000, 5000, 6000]
    assert out['start'] == 'equilibrium'
    out = run_json(capsys, 'fitmap', '--speed-rpm', '4500', '--clearance-um', '2', '6',
                   '--interference-um', '4', '12', '--unbalance-gmm', '20', '30', '--revs', '60',
                   '--transient-revs', '30', '--no-progress', '--output', str(tmp_path / 'f.png'),
                   '--data', str(tmp_path / 'f.csv'))
    assert len(out['cases']) == 8
    for r in out['cases']:                  # the vibrometer's 0-peak about the mean
        for a in 'xy':
            assert (0.5 * r[f'p2p_{a}_um'] - 1e-5 <= r[f'zero_peak_{a}_um']
                    <= r[f'p2p_{a}_um'] + 1e-5)          # (rows rounded to 1e-6 um)
    header = (tmp_path / 'f.csv').read_text().splitlines()[0]
    assert 'zero_peak_x_um' in header and 'zero_peak_y_um' in header
    by = {(r['clearance_um'], r['interference_um'], r['unbalance_gmm']): r
          for r in out['cases']}
    assert by[(6.0, 4.0, 20.0)]['max_abs_x_r_um'] > by[(2.0, 4.0, 20.0)]['max_abs_x_r_um']
    assert by[(2.0, 4.0, 30.0)]['max_abs_x_r_um'] > by[(2.0, 4.0, 20.0)]['max_abs_x_r_um']


def test_bifurcation_refuses_reversed_range(capsys):
    assert main(['bifurcation', '--speed-min-rpm', '9000', '--speed-max-rpm', '3000']) == 2
    assert 'need 0 < min < max' in capsys.readouterr().err


def test_console_script_runs():
    out = subprocess.run([sys.executable, '-m', 'spindle_sim.cli', 'stiffness', '--bearing',
                          '7008C', '--speed-rpm', '10000', '--clearance-um', '4',
                          '--interference-um', '10', '--json'], capture_output=True, text=True,
                         check=True)
    assert json.loads(out.stdout)['outer_ring'][0]['bearing'] == '7008C'


def test_low_speed_runs_at_the_default_step_and_bad_flags_are_named(capsys):
    out = run_json(capsys, 'simulate', '--speed-rpm', '500', '--duration-s', '0.6')
    assert out['rotation_frequency_hz'] == pytest.approx(500 / 60)
    assert main(['bifurcation', '--speeds', '3', '--threads', '99', '--no-progress']) == 2
    assert 'threads=99 is outside the allowed range' in capsys.readouterr().err
    assert main(['simulate', '--speed-rpm', '1500', '--duration-s', '0.05']) == 2
    err = capsys.readouterr().err
    assert 'duration_s=0.05' in err and 'at least 0.08 s' in err


def test_analysis_commands_take_the_rotor_and_the_probe_station(capsys):
    """spectrum, orbit, poincare, bifurcation and fitmap on the flexible rotor at a station
    other than the default: the station is named in the output and changes the numbers."""
    common = ('--rotor', 'flexible', '--speed-rpm', '8000')
    end = run_json(capsys, 'orbit', *common, '--duration-s', '0.1', '--transient-s', '0.05')
    front = run_json(capsys, 'orbit', *common, '--duration-s', '0.1', '--transient-s', '0.05',
                     '--probe-station', 'front_bearing')
    assert (end['rotor_model'], end['probe_station']) == ('flexible', 'shaft_end')
    assert front['probe_station'] == 'front_bearing'
    assert front['range_um'] > 0 and abs(front['range_um'] - end['range_um']) > 0.01
    sp = run_json(capsys, 'spectrum', *common, '--duration-s', '0.1', '--transient-s', '0.05',
                  '--probe-station', 'motor_rotor')
    assert sp['probe_station'] == 'motor_rotor' and sp['harmonics_x_um']['1X'] > 0
    pc = run_json(capsys, 'poincare', *common, '--revs', '80', '--transient-revs', '50',
                  '--probe-station', 'rear_bearing')
    assert pc['probe_station'] == 'rear_bearing' and len(pc['points_um']) == 30
    b = run_json(capsys, 'bifurcation', '--rotor', 'flexible', '--speed-min-rpm', '6000',
                 '--speed-max-rpm', '7000', '--speeds', '2', '--revs', '60',
                 '--transient-revs', '30', '--no-progress', '--probe-station', 'front_bearing')
    assert b['probe_station'] == 'front_bearing'
    assert all(r['max_abs_y_um'] > 0 and 'max_abs_y_r_um' not in r for r in b['speeds'])
    # the lumped model keeps its coordinate names in the rows, and refuses a station it lacks
    f = run_json(capsys, 'fitmap', '--speed-rpm', '6000', '--clearance-um', '4',
                 '--interference-um', '10', '--revs', '60', '--transient-revs', '30',
                 '--no-progress')
    row = f['cases'][0]
    assert row['rotor_model'] == 'lumped' and row['max_abs_y_r_um'] == row['max_abs_y_um']
    assert main(['orbit', '--rotor', 'lumped', '--probe-station', 'shaft_end']) == 2
    assert 'probe_station' in capsys.readouterr().err
