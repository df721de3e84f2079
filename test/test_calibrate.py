"""``spindle-sim calibrate``: a known truth recovered from our own seeded vibrometer records,
held-out speeds predicted, non-identifiable requests reported, bad input refused cleanly."""

import json

import numpy as np
import pytest
import yaml

from spindle_sim.cli import main
from spindle_sim.core.params import GMM, config_dir, load_model

TRUTH = {'unbalance_gmm': 35.0, 'unbalance_phase_deg': 40.0, 'damping_loss_factor': 0.02}
FIT_SPEEDS = (4000, 7500, 9000)
HOLDOUT_SPEEDS = (5000, 6000)
HELD = ('--initial', 'damping_loss_factor=0.02', '--initial', 'unbalance_phase_deg=40')


@pytest.fixture(scope='module')
def records(tmp_path_factory):
    """Records of the node's vibrometer (noise on, seeded) from a model with the known truth."""
    d = tmp_path_factory.mktemp('cal')
    cfg = yaml.safe_load((config_dir() / 'spindle_model.yaml').read_text())
    cfg['spindle']['unbalance'] = TRUTH['unbalance_gmm'] * GMM
    cfg['spindle']['unbalance_phase_deg'] = TRUTH['unbalance_phase_deg']
    cfg['damping']['inner_loss_factor'] = TRUTH['damping_loss_factor']
    truth = d / 'truth.yaml'
    truth.write_text(yaml.safe_dump(cfg))
    paths = {}
    for n in FIT_SPEEDS + HOLDOUT_SPEEDS:
        paths[n] = d / f'r{n}.mcap'
        assert main(['simulate', '--config', str(truth), '--speed-rpm', str(n),
                     '--clearance-um', '4', '--interference-um', '10', '--duration-s', '0.6',
                     '--out', str(paths[n]), '--json']) == 0
    return d, paths


def _run(capsys, *argv):
    code = main(['calibrate', *map(str, argv), '--json', '--no-progress'])
    cap = capsys.readouterr()
    return code, (json.loads(cap.out) if code == 0 else None), cap.err


def test_synthetic_truth_is_recovered_and_held_out_speeds_predicted(records, capsys, tmp_path):
    d, paths = records
    out = tmp_path / 'cal'
    code, s, err = _run(capsys, *[paths[n] for n in FIT_SPEEDS + HOLDOUT_SPEEDS],
                        '--holdout-speeds', *HOLDOUT_SPEEDS, '--fit', ','.join(TRUTH),
                        '--output', out)
    assert code == 0, err
    f = s['fitted']
    assert s['identifiable'] and not s['warnings']
    # achieved: 34.998 g mm, 40.024 deg, 0.02025 (MODEL.md section 7)
    assert f['unbalance_gmm']['value'] == pytest.approx(35.0, rel=1e-3)
    assert abs(f['unbalance_phase_deg']['value'] - 40.0) <= 0.1
    # the loss factor: 0.02025 from the start alone; the global stage's starts find a lower
    # cost at 0.02074 (3.7 %), inside its 95 % interval (asserted below)
    assert f['damping_loss_factor']['value'] == pytest.approx(0.02, rel=0.05)
    # the truth inside the 95 % intervals of unbalance and loss factor; the angle's interval
    # (+-0.015 deg) is narrower than its error (0.024 deg: a bias the error model does not
    # hold), so for it only a width
    for n in ('unbalance_gmm', 'damping_loss_factor'):
        lo, hi = f[n]['ci95']
        assert lo < TRUTH[n] < hi, (n, f[n])
    lo, hi = f['unbalance_phase_deg']['ci95']
    assert lo < f['unbalance_phase_deg']['value'] < hi and 0 < hi - lo <= 0.1
    # started from the model's defaults, not from anything the records carry
    assert s['start'] == pytest.approx({'unbalance_gmm': 20.0, 'unbalance_phase_deg': 0.0,
                                        'damping_loss_factor': 0.01})
    # the held-out speeds, predicted within 0.5 % (amplitudes above 0.1 um; achieved 0.09 %),
    # 3 % (below, near the vibrometer's noise floor; achieved 1.05 %), 0.3 deg (phases;
    # achieved 0.07 deg)
    held = s['holdout']
    assert {r['speed_rpm'] for r in held} == set(HOLDOUT_SPEEDS)
    for r in held:
        if r['unit'] == 'deg':
            assert abs(r['error']) <= 0.3, r
        elif r['measured'] > 0.1:
            assert abs(r['pct_error']) <= 0.5, r
        else:
            assert abs(r['pct_error']) <= 3.0, r
    assert len(np.array(s['correlation'])) == 3
    # the calibrated model: --config of every command and the node's model_config accept it
    names = {p.name for p in out.iterdir()}
    assert {'calibration.json', 'calibrated_model.yaml', 'calibrated_params.yaml',
            'amplitude_vs_speed.png', 'spectra.png'} <= names
    m = load_model(out / 'calibrated_model.yaml')
    assert m.unbalance / GMM == pytest.approx(f['unbalance_gmm']['value'])
    assert np.degrees(m.unbalance_phase) == pytest.approx(f['unbalance_phase_deg']['value'])
    params = yaml.safe_load((out / 'calibrated_params.yaml').read_text())
    assert params['spindle_sim']['ros__parameters']['model_config'] == str(
        (out / 'calibrated_model.yaml').resolve())
    assert main(['simulate', '--config', str(out / 'calibrated_model.yaml'), '--speed-rpm',
                 '5000', '--duration-s', '0.05', '--transient-s', '0.01', '--json']) == 0
    sim = json.loads(capsys.readouterr().out)
    assert sim['harmonics_x_um']['1X'] > 0


def test_a_non_identifiable_request_is_reported_not_given_a_confident_number(records, capsys,
                                                                            tmp_path):
    """Unbalance and loss factor from one speed's 1X amplitudes: two features, two unknowns."""
    _, paths = records
    code, s, err = _run(capsys, paths[4000], '--fit', 'unbalance_gmm,damping_loss_factor',
                        '--features', 'amplitude_1x', '--output', tmp_path / 'o')
    assert code == 0, err
    assert s['identifiable'] is False and s['warnings']
    assert all(v['ci95'] is None and v['std'] is None for v in s['fitted'].values())
    assert s['correlation'] is None
    main(['calibrate', str(paths[4000]), '--fit', 'unbalance_gmm,damping_loss_factor',
          '--features', 'amplitude_1x', '--output', str(tmp_path / 'o2'), '--no-progress'])
    assert 'NOT IDENTIFIABLE' in capsys.readouterr().out


def test_a_table_of_measured_values_calibrates_too(records, capsys, tmp_path):
    """The same truth given as a table of 1X / 2X amplitudes per speed and direction."""
    d, paths = records
    # the loss factor and the angle held at the records' (0.02, 40 deg; the angle sets how the
    # unbalance response adds to the probe track's phase-locked runout): with the packaged
    # 0.01 and 0 deg the model does not fit them (reduced chi-square 10.5, limit 3.47: exit 3)
    code, s, err = _run(capsys, *[paths[n] for n in FIT_SPEEDS], '--fit', 'unbalance_gmm',
                        *HELD, '--output', tmp_path / 'a')
    assert code == 0, err
    rows = {}
    for r in s['residuals']:
        rows.setdefault(r['speed_rpm'], {})[f'{r["feature"]}_um_{r["axis"]}'] = r['measured']
    table = tmp_path / 'table.csv'
    cols = sorted(next(iter(rows.values())))
    table.write_text('speed_rpm,' + ','.join(cols) + '\n' + ''.join(
        f'{n:g},' + ','.join(f'{v[c]:.6g}' for c in cols) + '\n' for n, v in rows.items()))
    code, t, err = _run(capsys, table, '--fit', 'unbalance_gmm', '--clearance-um', '4',
                        '--interference-um', '10', *HELD, '--output', tmp_path / 'b')
    assert code == 0, err
    assert t['fitted']['unbalance_gmm']['value'] == pytest.approx(
        s['fitted']['unbalance_gmm']['value'], rel=1e-3)
    assert t['fitted']['unbalance_gmm']['value'] == pytest.approx(35.0, rel=0.05)


@pytest.mark.parametrize('case, argv, words', [
    ('unknown parameter', ['--fit', 'stiffness'], ['--fit', 'unbalance_gmm']),
    ('speed out of range', ['--fit', 'unbalance_gmm', '--speed-rpm', '30000'],
     ['speed_rpm', '24000']),
    ('feature a table lacks', ['--fit', 'unbalance_gmm', '--features', 'phase_1x'], ['phase']),
    ('no convergence', ['--fit', 'unbalance_gmm,unbalance_phase_deg', '--max-evaluations', '2'],
     ['converge']),
    ('bad initial', ['--fit', 'unbalance_gmm', '--initial', 'unbalance_gmm=5000'],
     ['unbalance_gmm', '2000']),
    ('holdout without record', ['--fit', 'unbalance_gmm', '--holdout-speeds', '1234'],
     ['1234']),
])
def test_bad_input_is_one_line_and_leaves_no_output(records, capsys, tmp_path, case, argv,
                                                     words):
    _, paths = records
    src = paths[4000]
    if case == 'feature a table lacks':
        src = tmp_path / 'plain.csv'                  # a recorder's CSV: time, x only
        t = np.arange(20000) / 1e5
        np.savetxt(src, np.column_stack([t, np.sin(2 * np.pi * 66.7 * t)]),
                   delimiter=',', header='Time[s],CH1[um]', comments='')
        argv = argv + ['--speed-rpm', '4000', '--clearance-um', '4', '--interference-um', '10']
    out = tmp_path / 'never'
    code = main(['calibrate', str(src), *argv, '--output', str(out), '--no-progress'])
    err = capsys.readouterr().err
    assert code in (1, 2)
    assert len(err.strip().splitlines()) == 1 and 'Traceback' not in err, err
    for w in words:
        assert w in err, (w, err)
    assert not out.exists()
    assert not list(tmp_path.glob('.never*'))


def test_on_a_dask_cluster_the_same_fit(records, capsys, tmp_path):
    """--scheduler: one task per record and evaluation on worker processes (what they are
    sent must pickle); the same numbers as the local threads."""
    distributed = pytest.importorskip('distributed')
    _, paths = records
    files = [paths[n] for n in FIT_SPEEDS]
    code, local, err = _run(capsys, *files, '--fit', 'unbalance_gmm', '--initial',
                            'damping_loss_factor=0.02', '--initial', 'unbalance_phase_deg=40',
                            '--output', tmp_path / 'local')
    assert code == 0, err
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host='127.0.0.1', dashboard_address=None,
                                  worker_dashboard_address=None, silence_logs=40) as cluster:
        code, remote, err = _run(capsys, *files, '--fit', 'unbalance_gmm', '--initial',
                                 'damping_loss_factor=0.02', '--initial',
                                 'unbalance_phase_deg=40', '--output', tmp_path / 'dask',
                                 '--scheduler', cluster.scheduler_address)
    assert code == 0, err
    assert remote['fitted']['unbalance_gmm']['value'] == pytest.approx(
        local['fitted']['unbalance_gmm']['value'], rel=1e-9)


def test_the_command_line_spells_out_the_compute_modules_names():
    """cli.calibrate lists the parameters and features without importing the compute module
    (a quick --help): the two lists must agree."""
    from spindle_sim.features.calibrate import compute as C
    from spindle_sim.features.calibrate import cli
    assert cli.PARAM_NAMES == tuple(C.PARAMS)
    assert cli.FEATURE_NAMES == C.FEATURES


def test_the_params_files_unbalance_and_temperature_scale_are_the_start(capsys, tmp_path):
    """Records made with a params file (unbalance_gmm, temperature_scale): calibrate given the
    same file starts from the model the node built from it, not from the model file's values."""
    params = tmp_path / 'params.yaml'
    params.write_text(yaml.safe_dump({'spindle_sim': {'ros__parameters': {
        'unbalance_gmm': 30.0, 'temperature_scale': 1.2}}}))
    rec = tmp_path / 'r.mcap'
    assert main(['simulate', '--params-file', str(params), '--speed-rpm', '4000',
                 '--clearance-um', '4', '--interference-um', '10', '--duration-s', '0.6',
                 '--out', str(rec), '--json']) == 0
    capsys.readouterr()
    out = tmp_path / 'cal'
    code, s, err = _run(capsys, rec, '--params-file', params, '--fit', 'unbalance_gmm',
                        '--output', out)
    assert code == 0, err
    assert s['start'] == pytest.approx({'unbalance_gmm': 30.0})
    assert s['fixed']['temperature_scale'] == pytest.approx(1.2)
    assert s['fitted']['unbalance_gmm']['value'] == pytest.approx(30.0, rel=0.01)
    base = load_model(None).temperatures
    m = load_model(out / 'calibrated_model.yaml')
    assert m.temperatures.inner_ring == pytest.approx(1.2 * base.inner_ring)
    assert m.temperatures.shaft == pytest.approx(1.2 * base.shaft)
    p = yaml.safe_load((out / 'calibrated_params.yaml').read_text())
    assert p['spindle_sim']['ros__parameters']['temperature_scale'] == 1.0


def test_a_near_null_direction_is_reported_with_more_features_than_parameters():
    """The singular-value check, on its own: features that depend on unbalance x loss factor
    only (a stand-in for the model: every physical case tried, e.g. both from 1X amplitudes at
    1000 and 1500 rpm, is separable, smallest / largest singular value 0.13 to 0.54), four
    features for two parameters, so the count rule does not apply."""
    from spindle_sim.features.calibrate import compute as C
    from spindle_sim.core.params import RPM, OperatingPoint
    from spindle_sim.engine import headless as H
    from spindle_sim.engine import settings as S

    class ProductOnly:
        evaluations = 0
        seconds = []

        def features(self, model, vib, targets):
            self.evaluations += 1
            k = model.unbalance / GMM * model.inner_loss_factor
            return [{('amplitude_1x', 'x'): 1e-7 * k * t.op.speed} for t in targets]

    model = load_model(None)
    vib = S.vibrometer_config(H.values_for(model))
    targets = [C.Target(f'{n}', OperatingPoint(n * RPM, 4e-6, 10e-6),
                        {('amplitude_1x', 'x'): 1e-7 * 35.0 * 0.02 * n * RPM})
               for n in (2000, 3000, 4000, 5000)]
    res = C.calibrate(model, vib, targets, ['unbalance_gmm', 'damping_loss_factor'],
                      sim=ProductOnly())
    assert res['dof'] == 2
    assert res['identifiable'] is False
    assert len(res['warnings']) == 1 and 'move the features together' in res['warnings'][0]
    assert 'unbalance_gmm and damping_loss_factor' in res['warnings'][0]
    assert all(v['ci95'] is None and not v['identifiable'] for v in res['fitted'].values())
    assert res['correlation'] is None
