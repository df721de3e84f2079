"""One way to run an operating point (engine.point): simulate, spectrum and orbit take and refuse
the same steps with the same error, and give the same numbers for the same point."""

import json

import numpy as np
import pytest

from spindle_sim.cli import main
from spindle_sim.core.params import load_model, validate_inputs
from spindle_sim.core.rotor import rotor_model
from spindle_sim.engine import headless as H
from spindle_sim.engine import point as P

RUN = ['--speed-rpm', '10000', '--duration-s', '0.05', '--transient-s', '0.01', '--json']


def _run(capsys, cmd, *argv):
    code = main([cmd, *RUN, *argv])
    out, err = capsys.readouterr()
    return code, (json.loads(out) if code == 0 else err.strip().splitlines()[-1])


@pytest.mark.parametrize('rotor', ['lumped', 'flexible'])
def test_simulate_spectrum_orbit_take_the_same_steps(capsys, rotor):
    # 3e-5: refused by simulate (not a whole multiple of the 100 Hz blocks) and by spectrum
    # (a single RK4 step too long) before; a sample of 3 RK4 steps now, for all three
    got = {cmd: _run(capsys, cmd, '--step-s', '3e-5', '--rotor', rotor)
           for cmd in ('simulate', 'spectrum', 'orbit')}
    for cmd, (code, out) in got.items():
        assert code == 0, (cmd, out)
        assert out['divergences'] == 0
    ref = got['simulate'][1]
    for cmd in ('spectrum', 'orbit'):
        out = got[cmd][1]
        for key in ('p2p_x_um', 'p2p_y_um', 'mean_y_um', 'harmonics_x_um',
                    'natural_frequencies_hz', 'transient_s', 'probe_station'):
            assert out[key] == ref[key], (cmd, key)


@pytest.mark.parametrize('step, what', [
    ('1e-3', r'step_s=0.001 (sample_rate_hz=1000) is too large for the lumped rotor at 10000 '
             r'rpm: a sample takes at most 16 RK4 steps'),
    ('2e-3', 'step_s=0.002 is outside the allowed range 1e-06 to 0.001 s'),
    ('0', 'step_s=0.0 is outside the allowed range 1e-06 to 0.001 s')])
def test_simulate_spectrum_orbit_refuse_the_same_steps_alike(capsys, step, what):
    errors = set()
    for cmd in ('simulate', 'spectrum', 'orbit'):
        code, err = _run(capsys, cmd, '--step-s', step, '--rotor', 'lumped')
        assert code == 2 and what.replace('\\', '') in err, (cmd, err)
        errors.add(err.split(': error: ', 1)[1])
    assert len(errors) == 1                         # word for word the same


def test_the_refusal_names_the_largest_step_and_it_runs(capsys):
    code, err = _run(capsys, 'spectrum', '--step-s', '1e-3', '--rotor', 'lumped')
    largest = float(err.rsplit('allowed step_s up to ', 1)[1].split()[0])
    assert 1e-4 < largest < 1e-3
    # the largest whole-microsecond step below it runs, in 16 RK4 steps per sample
    step = int(largest * 1e6) * 1e-6
    code, out = _run(capsys, 'orbit', '--step-s', f'{step:g}', '--rotor', 'lumped')
    assert code == 0 and out['divergences'] == 0


def test_a_recording_keeps_the_node_stream_rates(tmp_path, capsys):
    assert main(['simulate', '--step-s', '3e-5', '--out', str(tmp_path / 'x.mcap')]) == 2
    err = capsys.readouterr().err
    assert 'whole multiple of publish_rate_hz = 100 Hz' in err
    # the analysed run fits the rates it does not use to the sample rate
    v = H.values_for(load_model(), step_s=3e-5, analysis=True)
    assert v['vibrometer.bandwidth_hz'] <= 0.45 * v['sample_rate_hz']
    assert round(v['sample_rate_hz'] / v['publish_rate_hz'], 9).is_integer()


def test_calibration_runs_the_engine_way(model):
    """run_point (calibrate's) gives the engine's samples: the same system, substeps and start
    as headless.steady's integrator."""
    rotor = rotor_model('lumped', model)
    op = validate_inputs(10000, 4, 10)
    states, rest = P.run_point(rotor, model, op, 1e5, 2000)
    values = H.values_for(model, speed_rpm=10000.0, clearance_um=4.0, interference_um=10.0,
                          rotor_model='lumped', analysis=True)
    from spindle_sim.engine.integrator import Integrator
    integ = Integrator(values, model, rotor, H.StderrLog(False))
    blk = integ.chunk(2, sync=True, most=2000)
    scale = np.ptp(states[:, 1])
    assert np.max(np.abs(blk.states[:, :6] - states[:, :6])) < 1e-6 * scale
    with pytest.raises(ValueError, match='step_s=2e-07 is outside the allowed range'):
        P.run_point(rotor, model, op, 5e6, 10)        # a record's rate: the same step rule


def test_figures_and_poincare_phase_run_the_engine_way(model, tmp_path):
    """The figures' steady points and the phase trajectory of ``poincare --output`` run through
    the engine: the same samples as the core's reference run where it settles, the start from
    the bore centre as the node's ``start`` parameter, and the engine's step rule."""
    from spindle_sim.core.analysis import steady_run
    from spindle_sim.features.figures.compute import FigureSet
    from spindle_sim.features.sweeps.compute import phase_trajectory
    figs = FigureSet(model, tmp_path, rotor='lumped')
    op = validate_inputs(4000, 4, 10)
    for start, transient in (('equilibrium', 0.1), ('centre', 0.0)):
        run = figs._steady(op, duration=0.2, transient=transient, start=start)
        ref = steady_run(model, op, duration=0.2, transient=transient, start=start,
                         rotor=figs.rotor)
        scale = np.ptp(ref.signal('y'))
        assert run.signal('y').shape == ref.signal('y').shape
        assert np.max(np.abs(run.signal('y') - ref.signal('y'))) < 1e-6 * scale
        assert np.allclose(run.t, ref.trajectory.t[ref.steady])
    centre, _ = P.run_point(figs.rotor, model, op, 1e5, 10, start='centre')
    rest, _ = P.run_point(figs.rotor, model, op, 1e5, 10, start='equilibrium')
    assert np.max(np.abs(centre[:, :6] - rest[:, :6])) > 1e-7       # the start is applied
    x, v = phase_trajectory(model, op, figs.rotor, None, dt=1e-5, start='equilibrium')
    assert x.shape == v.shape and x.shape[0] == int(round(20 * 60 / 4000 / 1e-5))
    with pytest.raises(ValueError, match='step_s=0.002 is outside the allowed range'):
        phase_trajectory(model, op, figs.rotor, None, dt=2e-3, start='equilibrium')
