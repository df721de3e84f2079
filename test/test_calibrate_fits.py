"""``spindle-sim calibrate`` finds the answer or says it cannot: the bearing fits as parameters
(bounded by the model file's tolerance classes), critical speeds as features, non-periodic
records left out, the goodness-of-fit verdict and its exit status, exact fits, unreachable
values named (issue: the silent failures of a new user's first tries)."""

import json

import pytest
import yaml

from spindle_sim.features.calibrate import compute as C
from spindle_sim.cli import main
from spindle_sim.core.params import GMM, config_dir, load_model

RIG = str(config_dir() / 'ht170_rig.yaml')


@pytest.fixture(scope='module')
def truth(tmp_path_factory):
    d = tmp_path_factory.mktemp('fits')
    cfg = yaml.safe_load((config_dir() / 'spindle_model.yaml').read_text())
    cfg['spindle']['unbalance'] = 35.0 * GMM
    path = d / 'truth.yaml'
    path.write_text(yaml.safe_dump(cfg))
    return d, path


def _record(truth, n, clearance, duration=0.6):
    d, cfg = truth
    path = d / f'c{clearance:g}_{n}.mcap'
    if not path.exists():
        assert main(['simulate', '--config', str(cfg), '--speed-rpm', str(n), '--clearance-um',
                     str(clearance), '--interference-um', '10', '--duration-s', str(duration),
                     '--out', str(path), '--json']) == 0
    return path


def _run(capsys, *argv):
    capsys.readouterr()                   # what made the records
    code = main(['calibrate', *map(str, argv), '--json', '--no-progress'])
    cap = capsys.readouterr()
    return code, (json.loads(cap.out) if cap.out.strip() else None), cap.err


def test_the_rig_file_carries_its_fits_and_their_tolerance_classes():
    m = load_model(RIG)
    assert m.fits.clearance * 1e6 == pytest.approx(6.0)
    assert m.fits.interference * 1e6 == pytest.approx(10.0)
    front, rear = m.fits.bearings
    assert (front.bearing, rear.bearing) == ('7009C', '7008C')
    # H6/h5 at 75 and 68 mm: 0 to 32 um diametral, 0 to 16 um radial
    assert [v * 1e6 for v in front.clearance_range] == pytest.approx([0.0, 16.0])
    # phi 45 H5/k5: -9 to 13 um; phi 40 H6/k5: -14 to 13 um diametral interference
    assert [v * 1e6 for v in front.interference_range] == pytest.approx([-9.0, 13.0])
    assert [v * 1e6 for v in rear.interference_range] == pytest.approx([-14.0, 13.0])
    lo, hi, why = C.bounds_for(m, 'clearance_um', [6000.0])
    assert (lo, hi) == pytest.approx((0.0, 16.0)) and 'H6/h5 (7009C)' in why
    lo, hi, why = C.bounds_for(m, 'interference_um')
    assert (lo, hi) == pytest.approx((0.0, 13.0)) and 'H5/k5 (7009C)' in why
    # without fits in the model file: the validator's ranges
    assert C.bounds_for(load_model(None), 'clearance_um')[:2] == (0.0, 30.0)


def test_a_derived_range_that_disagrees_with_the_deviations_is_refused(tmp_path):
    cfg = yaml.safe_load(open(RIG).read())
    cfg['fits']['bearings']['7009C']['derived']['clearance_um'] = [0, 12]
    bad = tmp_path / 'bad.yaml'
    bad.write_text(yaml.safe_dump(cfg))
    with pytest.raises(ValueError, match=r'7009C\.derived\.clearance_um.*\[0, 16\]'):
        load_model(bad)


def test_critical_speed_ranges_parse_by_order():
    got = C.parse_critical(['12000-14000', '6000-8000', '2X:6000-8000'])
    assert [(c.name, c.low, c.high) for c in got] == [
        ('1X:1', 6000, 8000), ('1X:2', 12000, 14000), ('2X:1', 6000, 8000)]
    c = got[0]
    assert c.residual(7000) == 0 and c.residual(9000) == pytest.approx(0.5)
    assert c.residual(5000) == pytest.approx(-0.5)
    for bad in ('6000', '3X:1-2', '8000-6000', 'a-b'):
        with pytest.raises(ValueError, match='critical'):
            C.parse_critical([bad])


def test_clearance_and_unbalance_recovered_with_a_non_periodic_record_left_out(truth, capsys,
                                                                              tmp_path):
    """Records at C0 7 um (not the default 4) and 35 g mm; at 9000 rpm the motion is
    non-periodic (its features jump with the parameters): left out with a note."""
    paths = [_record(truth, n, 7.0) for n in (3000, 5000, 7000, 9000)]
    code, s, err = _run(capsys, *paths, '--fit', 'clearance_um,unbalance_gmm', '--bounds',
                        'clearance_um=0:16', '--output', tmp_path / 'o')
    assert code == 0, err
    assert s['verdict'] == 'fits' and s['fit_ok'] and s['exit_status'] == 0
    f = s['fitted']
    # achieved 7.0004 um and 34.995 g mm: within 5 % is the promise
    assert f['clearance_um']['value'] == pytest.approx(7.0, rel=0.05)
    assert f['unbalance_gmm']['value'] == pytest.approx(35.0, rel=0.05)
    assert f['clearance_um']['bounds'] == [0.0, 16.0]
    for n in ('clearance_um', 'unbalance_gmm'):
        lo, hi = f[n]['ci95']
        assert lo < f[n]['value'] < hi
    assert s['left_out'] == [str(paths[-1])]
    assert any('non-periodic' in n and '9000' in n for n in s['notes'])
    # the calibrated model carries the fitted fits: fig22 / simulate --config take them
    m = load_model(tmp_path / 'o' / 'calibrated_model.yaml')
    assert m.fits.clearance * 1e6 == pytest.approx(f['clearance_um']['value'])


def test_the_new_users_case_is_recovered_or_refused_never_confidently_wrong(truth, capsys,
                                                                          tmp_path):
    """The issue's case: C0 4 um, 35 g mm at three speeds between 8000 and 12000 rpm, partly
    non-periodic, --fit unbalance_gmm (it returned the start value 20 g mm with +-0.18)."""
    paths = [_record(truth, n, 4.0) for n in (8000, 10000, 12000)]
    code, s, err = _run(capsys, *paths, '--fit', 'unbalance_gmm', '--output', tmp_path / 'o')
    v = s['fitted']['unbalance_gmm']
    if code == 0:
        assert v['value'] == pytest.approx(35.0, rel=0.05)
    else:
        assert code == C.EXIT_DOES_NOT_FIT and v['ci95'] is None
    assert v['value'] != pytest.approx(20.0, rel=1e-3) or v['ci95'] is None


def test_a_one_row_table_fits_its_one_parameter_exactly(truth, capsys, tmp_path):
    path = _record(truth, 8000, 4.0)
    code, s, err = _run(capsys, path, '--fit', 'unbalance_gmm', '--features', 'amplitude_1x',
                        '--output', tmp_path / 'a')
    meas = {r['axis']: r['measured'] for r in s['residuals']}
    table = tmp_path / 'one.csv'
    table.write_text(f'speed_rpm,amplitude_1x_um_x\n8000,{meas["x"]:.6f}\n')
    code, s, err = _run(capsys, table, '--fit', 'unbalance_gmm', '--clearance-um', '4',
                        '--interference-um', '10', '--output', tmp_path / 'b')
    assert code == 0, err
    assert s['verdict'] == 'exact' and 'fitted exactly' in s['message']
    v = s['fitted']['unbalance_gmm']
    assert v['value'] == pytest.approx(35.0, rel=0.01) and v['ci95'] is None
    assert abs(s['residuals'][0]['sigma_error']) < 0.1


def test_an_unreachable_measured_value_is_named_and_exits_non_zero(capsys, tmp_path):
    table = tmp_path / 'far.csv'
    table.write_text('speed_rpm,amplitude_1x_um_x\n5000,400\n')
    code, s, err = _run(capsys, table, '--fit', 'unbalance_gmm', '--bounds',
                        'unbalance_gmm=0:100', '--clearance-um', '4', '--interference-um', '10',
                        '--output', tmp_path / 'o')
    assert code == C.EXIT_DOES_NOT_FIT == 3
    assert s['verdict'] == 'unreachable' and s['fitted']['unbalance_gmm']['ci95'] is None
    u, = s['unreachable']
    assert u['feature'] == 'amplitude_1x' and u['measured'] == pytest.approx(400.0)
    lo, hi = u['reachable']
    assert 0 <= lo < hi < 400
    assert 'unbalance_gmm 0 to 100' in u['message'] and 'unreachable' in err
    assert (tmp_path / 'o' / 'calibration.json').is_file()


def test_critical_speed_ranges_alone_identify_the_clearance(capsys, tmp_path):
    """Ranges around the model's own crossings at C0 9 um (2X 4830, 1X 9650 rpm, read off the
    Campbell diagram here): the set of clearances meeting both holds 9 and is narrow."""
    m = load_model(RIG)
    from spindle_sim.core.rotor import rotor_model
    cross = C.crossings(rotor_model('flexible', m), m, 9.0, 10.0)
    s1, s2 = cross[1.0][0], cross[2.0][0]
    code, s, err = _run(capsys, '--config', RIG, '--critical-speeds-rpm',
                        f'{s1 - 150:.0f}-{s1 + 150:.0f}', f'2X:{s2 - 150:.0f}-{s2 + 150:.0f}',
                        '--fit', 'clearance_um', '--global-samples', '8',
                        '--output', tmp_path / 'o')
    assert code == 0, err
    assert s['verdict'] == 'feasible set' and all(r['met'] for r in s['critical'])
    lo, hi = s['fitted']['clearance_um']['feasible']
    assert lo <= 9.0 <= hi and hi - lo < 1.5
    assert s['records'] == []


def test_the_rigs_ranges_read_as_two_1x_crossings_cannot_be_met(capsys, tmp_path):
    """The rig's two ranges as the 1X crossings of the model's two lowest modes: no clearance
    the classes allow puts the second in 12000-14000 rpm; named, with what the model reaches."""
    code, s, err = _run(capsys, '--config', RIG, '--critical-speeds-rpm', '6000-8000',
                        '12000-14000', '--fit', 'clearance_um', '--global-samples', '6',
                        '--output', tmp_path / 'o')
    assert code == 3
    assert s['verdict'] == 'unreachable'
    u, = s['unreachable']
    assert u['axis'] == '1X:2' and u['reachable'][0] > 14000


def test_bounds_outside_the_tolerance_classes_are_refused(capsys, tmp_path):
    code, s, err = _run(capsys, '--config', RIG, '--critical-speeds-rpm', '6000-8000',
                        '--fit', 'clearance_um', '--bounds', 'clearance_um=2:20',
                        '--output', tmp_path / 'o')
    assert code == 2 and 'clearance_um=2:20' in err and '16' in err and 'H6/h5' in err
    assert not (tmp_path / 'o').exists()
    code, s, err = _run(capsys, '--config', RIG, '--fit', 'clearance_um',
                        '--output', tmp_path / 'o')
    assert code == 2 and 'critical speeds' in err


def test_analyze_and_compare_name_each_amplitude_per_direction(tmp_path, capsys):
    """0-peak about the mean and p-p per direction, each under its own name; an offset (a
    vibrometer has no absolute zero) changes neither."""
    import numpy as np
    t = np.arange(40000) / 1e5
    f = 100.0
    x = 3.0 + 2.0 * np.cos(2 * np.pi * f * t) + 1.0 * np.cos(2 * np.pi * 2 * f * t)
    y = 1.5 * np.cos(2 * np.pi * f * t)
    paths = []
    for k, off in enumerate((0.0, 50.0)):
        p = tmp_path / f'r{k}.csv'
        np.savetxt(p, np.column_stack([t, x + off, y - off]), delimiter=',',
                   header='Time[s],CH1[um],CH2[um]', comments='')
        paths.append(str(p))
    assert main(['analyze', paths[0], '--speed-rpm', '6000', '--filter-window', '1',
                 '--json']) == 0
    r, = json.loads(capsys.readouterr().out)['files']
    xm = x - x.mean()
    assert r['zero_peak_x_um'] == pytest.approx(np.abs(xm).max(), rel=1e-4)
    assert r['p2p_x_um'] == pytest.approx(np.ptp(x), rel=1e-4)
    assert r['zero_peak_y_um'] == pytest.approx(1.5, rel=1e-3)
    assert r['p2p_x_um'] < 2 * r['zero_peak_x_um']       # asymmetric: 0-peak > half the p-p
    assert main(['compare', *paths, '--speed-rpm', '6000', '--filter-window', '1',
                 '--json']) == 0
    e = json.loads(capsys.readouterr().out)['pairs'][0]['errors']
    assert abs(e['zero_peak_x']['abs_error_um']) < 1e-6
    assert abs(e['range_y']['abs_error_um']) < 1e-6


def test_commands_take_the_fits_from_the_model_file_unless_a_flag_gives_them(capsys):
    argv = ['fig22', '--config', RIG, '--speed-rpm', '3000', '6000', '2', '--duration-s',
            '0.08', '--transient-s', '0.03', '--json']
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert (out['clearance_um'], out['interference_um']) == (6.0, 10.0)
    assert out['fits_from'] == {'clearance_um': 'the model file',
                                'interference_um': 'the model file'}
    assert main(argv + ['--clearance-um', '3']) == 0
    out = json.loads(capsys.readouterr().out)
    assert out['clearance_um'] == 3.0 and out['fits_from']['clearance_um'] == 'flag'
    row = out['speeds'][0]
    assert {'zero_peak_x_um', 'zero_peak_y_um', 'p2p_x_um', 'p2p_y_um', 'max_abs_x_um',
            'max_abs_y_um', 'amplitude_1x_x_um'} <= set(row)
    # simulate: the packaged model has no fits (the old default 4 um); the rig's file has 6
    for cfg, c in ((None, 4.0), (RIG, 6.0)):
        assert main(['simulate', *(['--config', cfg] if cfg else []), '--speed-rpm', '3000',
                     '--duration-s', '0.08', '--transient-s', '0.02', '--json']) == 0
        s = json.loads(capsys.readouterr().out)
        assert s['clearance_um'] == c and s['interference_um'] == 10.0
        assert s['zero_peak_x_um'] <= s['p2p_x_um']
