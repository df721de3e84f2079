"""The rclpy-free engine: ramps, every parameter change, headless analysis, diagnostics."""

import math

import numpy as np
import pytest

from spindle_sim.core.analysis import steady_run
from spindle_sim.core.params import RPM, validate_inputs
from spindle_sim.core.rotor import rotor_model
from spindle_sim.engine import headless as H
from spindle_sim.engine import settings as S
from spindle_sim.engine.diagnostics import DiagnosticsReporter
from spindle_sim.engine.integrator import Integrator
from spindle_sim.engine.pipeline import Simulation

from fakes import Collect, Log

FS = 100e3


def test_ramp_is_continuous_and_lands_on_the_target(model):
    """Speed ramps at the set acceleration; the shaft (unbalance) angle never jumps."""
    values = dict(S.defaults(), spindle_acceleration_rpm_s=20000.0)
    integ = Integrator(values, model, rotor_model(), Log())
    integ.apply({'speed_rpm': 7000.0})
    angles, speeds, ends = [], [], []
    for _ in range(10):                                  # 100 ms; the ramp takes 50 ms
        b = integ.chunk(1, sync=True)
        angles.append(b.rev0 * 2 * math.pi + b.angles)
        speeds.append((b.omega0, b.omega1))
        ends.append(b.states[-1])
    a = np.concatenate(angles)
    w = np.diff(a) * FS                                  # rad/s between samples
    assert np.all(np.diff(w) >= -1e-6)                   # monotone up, no jump at boundaries
    acc = np.diff(w) * FS
    ramp = acc[acc > 1.0]
    assert np.median(ramp) == pytest.approx(20000.0 * RPM, rel=1e-3)
    assert integ.omega == 7000.0 * RPM and speeds[-1] == (7000.0 * RPM, 7000.0 * RPM)
    assert w[-1] == pytest.approx(7000.0 * RPM, rel=1e-9)
    assert np.all(np.isfinite(np.array(ends)))
    assert integ.info['system_rpm'] == pytest.approx(7000.0)        # exact retune on landing


def extremes(name, model):
    """The smallest and largest values of ``name`` the validator accepts with every other
    parameter at its default (bisection from the default toward each end of its range)."""
    spec = S.SPEC[name]
    base = S.defaults()

    def ok(v):
        try:
            S.validate(dict(base, **{name: v}), [name], model)
            return True
        except ValueError:
            return False
    out = []
    for bound in (spec.low, spec.high):
        if ok(bound):
            out.append(bound)
            continue
        good, bad = float(spec.default), float(bound)
        for _ in range(40):
            mid = 0.5 * (good + bad)
            good, bad = (mid, bad) if ok(int(mid) if spec.kind == 'integer' else mid) else \
                (good, mid)
        out.append(int(good) if spec.kind == 'integer' else good)
    return out


def settable():
    """Every parameter the node lets a user change, with the values to go between."""
    for spec in S.SPECS:
        # real_time_factor paces threads: test_paced_clearance_change_and_real_time_factors
        if spec.read_only or spec.group == 'recording' or spec.name == 'real_time_factor':
            continue
        if spec.choices:
            yield spec.name, list(spec.choices)
        elif spec.kind == 'bool':
            yield spec.name, [not spec.default, spec.default]
        elif spec.low is not None:
            yield spec.name, None                    # range: its extremes (bisected)


@pytest.mark.parametrize('name,choices', list(settable()))
def test_every_parameter_changes_extreme_to_extreme_without_divergence(model, name, choices):
    """Each parameter from one end of what is accepted to the other and back, while
    running: the integration never diverges and the stream stays contiguous."""
    values = [*extremes(name, model), *extremes(name, model)[::-1]] if choices is None \
        else choices
    log = Log()
    sink = Collect()
    base = dict(S.defaults(), real_time_factor=0.0, spindle_acceleration_rpm_s=100000.0)
    sim = Simulation(base, model, sink, log)
    sim.run(20000)
    for v in values:
        S.validate(dict(sim.integ.values, **{name: v}), [name], model,
                   speed_now_rpm=sim.speed_rpm)
        sim.apply({name: v})
        sim.run(int(0.4 * FS) if name != 'speed_rpm' else int(0.5 * FS))
    for _ in range(40):                              # until every ramp has landed
        if not sim.integ.ramping:
            break
        sim.run(5000)
    sim.run(20000)
    assert not sim.integ.ramping
    assert sim.integ.divergences == 0, log.errors[:2]
    ns = np.array(sink.clocks)
    assert np.all(np.diff(ns) > 0)
    blocks = np.diff(ns) // 10000                    # samples per block, each a whole block
    assert np.all(blocks >= 100) and np.all(blocks <= 10000)
    assert sim.stats['published_index'] * 10000 == ns[-1]
    snap = sim.snapshot()
    assert np.all(np.isfinite(snap['p2p']))


def test_clearance_30_to_4_um_ramps_in_without_divergence(model):
    """The reported case: clearance_um 30, then 4 (the rings would be 26 um in the bore)."""
    sink = Collect()
    sim = Simulation(dict(S.defaults(), real_time_factor=0.0), model, sink, Log())
    sim.apply({'clearance_um': 30.0})
    sim.run(int(5 * FS))
    assert sim.integ.applied['clearance_um'] == 30.0
    sim.apply({'clearance_um': 4.0})
    sim.run(int(5 * FS))
    assert sim.integ.applied['clearance_um'] == 4.0
    assert sim.integ.divergences == 0
    assert sim.integ.info['supports']['left']['clearance'] < 5e-6


def test_headless_steady_matches_the_core_and_memory_stays_bounded(model, tmp_path):
    values = H.values_for(model, speed_rpm=10000.0, clearance_um=4.0, interference_um=10.0)
    data = tmp_path / 'd.npz'
    s = H.steady(model, values, 1.0, 0.2, data=str(data))
    ref = steady_run(model, validate_inputs(10000, 4, 10), 1.0, 0.2,
                     rotor=rotor_model(values['rotor_model'])).summary
    for k in ('p2p_x', 'p2p_y', 'max_abs_y', 'mean_x', 'range'):
        assert s[k] == pytest.approx(ref[k], rel=1e-9, abs=1e-15), k
    for axis in 'xy':
        for o, a in ref[f'harmonics_{axis}'].items():
            assert s[f'harmonics_{axis}'][o] == pytest.approx(a, rel=1e-7, abs=1e-15)
    assert s['natural_frequencies'] == pytest.approx(ref['natural_frequencies'], rel=1e-9)
    cols = np.load(data)
    names = rotor_model(values['rotor_model']).dof_names
    assert sorted(cols) == sorted(['t_s'] + [f'{n}_m' for n in names])
    assert {'x_shaft_end_m', 'y_shaft_end_m', 'x_bL_m', 'y_bR_m'} <= set(cols)
    assert cols['t_s'].size == 100000 and cols['t_s'][0] == pytest.approx(1e-5)
    assert not list(tmp_path.glob('*.part'))


@pytest.mark.parametrize('ending', ['.csv', '.npy', '.npz'])
def test_column_writer_streams_and_leaves_nothing_on_abort(tmp_path, ending):
    from spindle_sim.io.columns import ColumnWriter
    w = ColumnWriter(tmp_path / f'a{ending}', ['t', 'x'], 5)
    w.write([np.arange(3.0), np.arange(3.0) * 2])
    w.write([np.arange(3.0, 5.0), np.arange(3.0, 5.0) * 2])
    path = w.close()
    if ending == '.csv':
        back = np.genfromtxt(path, delimiter=',', names=True)
    else:
        back = np.load(path)
    assert np.array_equal(back['x'], np.arange(5.0) * 2)
    w = ColumnWriter(tmp_path / f'b{ending}', ['t'], 5)
    w.write([np.zeros(2)])
    w.abort()
    assert sorted(p.name for p in tmp_path.iterdir()) == [f'a{ending}']
    with pytest.raises(ValueError, match='data='):
        ColumnWriter(tmp_path / 'c.txt', ['t'], 1)


def test_diagnostics_warn_on_overruns_and_say_n_a_not_nan(model):
    sim = Simulation(dict(S.defaults(), real_time_factor=0.0, speed_rpm=0.0), model,
                     Collect(), Log())
    sim.run(50000)
    level, message, values = sim.report()
    assert level == 0, message
    v = dict(values)
    assert math.isnan(v['amplitude_1x_x_um'])           # standstill: nothing to fit
    from spindle_sim.engine.messages import fmt
    assert fmt(v['amplitude_1x_x_um']) == 'n/a' and fmt(v['real_time_factor']) == 'n/a'
    rep = DiagnosticsReporter()
    snap = sim.snapshot()
    rep.report(snap, sim.integ.values, sim.reference, FS, wall=0.0)
    snap['overruns'] += 14
    level, message, values = rep.report(snap, sim.integ.values, sim.reference, FS, wall=1.0)
    assert level == 1 and '14 block(s) published late' in message
    assert dict(values)['overruns_last_interval'] == 14
    level, message, _ = rep.report(snap, sim.integ.values, sim.reference, FS, wall=2.0)
    assert level == 0                                   # none in the last interval


def test_headless_values_refuse_bad_steps_and_durations(model):
    for step, what in ((0.0, 'step_s=0.0'), (math.nan, 'step_s=nan'), (-1e-5, 'step_s=-1e-05'),
                       (math.inf, 'step_s=inf'), (3e-6, 'whole multiple')):
        with pytest.raises(ValueError, match=what.replace('(', r'\(')):
            H.values_for(model, step_s=step)
    values = H.values_for(model, speed_rpm=10000.0)
    for d in (math.inf, math.nan, 0.0, -1.0, 1e9):
        with pytest.raises(ValueError, match='duration_s'):
            H.samples_for(values, d)


def test_a_first_start_says_it_is_compiling_before_it_does(model, monkeypatch):
    rotor = rotor_model()
    said = []

    class Said(Log):
        def info(self, text):
            said.append(text)
    monkeypatch.setattr(type(rotor), 'integrator_cached', lambda self: False)
    Simulation(dict(S.defaults(), real_time_factor=0.0), model, Collect(), Said(), rotor)
    assert said and said[0].startswith('compiling the integrator, first start only')
    said.clear()
    monkeypatch.setattr(type(rotor), 'integrator_cached', lambda self: True)
    Simulation(dict(S.defaults(), real_time_factor=0.0), model, Collect(), Said(), rotor)
    assert not any(s.startswith('compiling the integrator, first') for s in said)


def _until(cond, timeout, what):
    import time
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return
        time.sleep(0.01)
    raise AssertionError(f'timed out after {timeout} s waiting for {what}')


def test_any_accepted_real_time_factor_paces_and_1_restores_it(model):
    """Tiny factors (1e-300, the smallest double) pace without overflow and without stopping
    the threads; back at 1.0 the stream moves again (the pacing waits in slices)."""
    sim = Simulation(dict(S.defaults(), real_time_factor=1.0), model, Collect(), Log())
    sim.start()
    try:
        _until(lambda: sim.stats['published_index'] > 5000, 60.0, 'the first blocks')
        import time
        for tiny in (1e-300, 5e-324, 1e-6):
            sim.apply({'real_time_factor': tiny})
            time.sleep(0.3)                         # what was due before the change goes out
            i0 = sim.stats['published_index']
            time.sleep(0.3)
            assert sim.stats['published_index'] == i0, tiny     # paced: next block far away
            assert sim.running
        sim.apply({'real_time_factor': 1.0})
        i0 = sim.stats['published_index']
        _until(lambda: sim.stats['published_index'] > i0 + 20000, 30.0, 'samples at 1.0')
        assert sim.running
    finally:
        sim.stop()


def test_rotor_model_and_probe_station_select_what_the_vibrometer_sees(model):
    """The flexible model through the same engine; the probe at another station; a station the
    model lacks is refused naming the allowed ones."""
    values = H.values_for(model, speed_rpm=10000.0, clearance_um=6.0, interference_um=10.0,
                          rotor_model='flexible')
    end = H.steady(model, values, 0.1, 0.05)
    front = H.steady(model, dict(values, probe_station='front_bearing'), 0.1, 0.05)
    assert end['probe_station'] == 'shaft_end' and front['probe_station'] == 'front_bearing'
    assert end['divergences'] == 0 and front['divergences'] == 0
    assert end['p2p_x'] != front['p2p_x']           # another place on the shaft moves otherwise
    sink = Collect()
    sim = Simulation(dict(values, probe_station='front_bearing'), model, sink, Log())
    sim.run(5000, diagnostics_every=5000)
    assert sim.rotor.name == 'flexible' and sim.integ.station == 'front_bearing'
    v = dict(sim.report()[2])
    assert v['rotor_model'] == 'flexible' and v['probe_station'] == 'front_bearing'
    with pytest.raises(ValueError, match='probe_station=.nowhere.*shaft_end'):
        H.values_for(model, rotor_model='flexible', probe_station='nowhere')
    with pytest.raises(ValueError, match='rotor_model'):
        H.values_for(model, rotor_model='rigid')


def test_paced_clearance_change_and_real_time_factors(model):
    """The threaded, paced path (async retunes) through the reported change, clearance 30 then
    4 um, at real_time_factor 20, then 0 and back: no divergence, the stream goes on (progress
    checked by the sample counter, not by the clock)."""
    sink = Collect()
    sim = Simulation(dict(S.defaults(), real_time_factor=20.0), model, sink, Log())
    sim.start()
    try:
        _until(lambda: sim.stats['published_index'] > 20000, 60.0, 'the first blocks')
        sim.apply({'clearance_um': 30.0})
        _until(lambda: sim.integ.applied['clearance_um'] == 30.0, 60.0, 'clearance 30 um')
        sim.apply({'clearance_um': 4.0, 'real_time_factor': 0.0})
        _until(lambda: sim.integ.applied['clearance_um'] == 4.0, 60.0, 'clearance 4 um')
        sim.apply({'real_time_factor': 20.0})
        i0 = sim.stats['published_index']
        _until(lambda: sim.stats['published_index'] > i0 + 20000, 60.0, 'samples after')
    finally:
        sim.stop()
    assert sim.integ.divergences == 0
    ns = np.array(sink.clocks)
    assert np.all(np.diff(ns) == 10_000_000)          # every block, in order, none twice


def test_a_sink_that_fails_ends_the_headless_run_with_its_error(model):
    """A full disk under simulate --out: the run stops and says so (exit 1 from the CLI),
    instead of reporting a complete file."""
    class Full(Collect):
        n = 0

        def write(self, key, data, ns):
            self.n += 1
            if self.n > 50:
                self.failed = True
                raise OSError(28, 'No space left on device')

        def ok(self):
            return not getattr(self, 'failed', False)
    sim = Simulation(dict(S.defaults(), real_time_factor=0.0), model, Full(), Log())
    with pytest.raises(OSError, match='stopped after .* of 100000 samples.*No space left'):
        sim.run(100000)


# unbalance 2000 g mm at 24000 rpm is refused (its force is beyond what a bore holds), so a
# mid value runs an unbalance at speed: at 24000 rpm and clearance 30 um a loose ring flung
# across its gap presses deeper than the contact table reaches; the validator's rattling check
# (an energy bound, then a trial run) refuses it by name instead of accepting a diverging run
UNBALANCED = 50.0
CORNERS = [(n, c, u, i) for n in (0.0, 24000.0) for c in (0.0, 30.0)
           for u in (0.0, UNBALANCED, 2000.0) for i in (0.0, 30.0)]


@pytest.mark.parametrize('speed,clearance,unbalance,interference', CORNERS)
def test_corners_of_the_parameter_box_integrate_or_are_refused_by_name(
        model, speed, clearance, unbalance, interference):
    """Every corner of speed x clearance x unbalance x interference: the validator refuses it
    with a reason naming the combination, or the engine integrates it without diverging."""
    try:
        values = H.values_for(model, speed_rpm=speed, clearance_um=clearance,
                              unbalance_gmm=unbalance, interference_um=interference)
    except ValueError as e:
        text = str(e)
        assert (('unbalance_gmm' in text and 'speed_rpm' in text)
                or ('clearance_um' in text and 'closes' in text)), text
        assert unbalance >= UNBALANCED, text
        return
    log = Log()
    sim = Simulation(values, model, Collect(), log)
    sim.run(30000)
    assert sim.integ.divergences == 0, log.errors[:1]
    assert np.all(np.isfinite(sim.snapshot()['p2p']))


@pytest.mark.parametrize('rotor_name', ['flexible', 'lumped'])
def test_the_engines_probe_chunks_are_the_states_columns(model, rotor_name):
    """Integrator(outputs='probe') (what the node and the recorder run) keeps the probe's
    position and velocity of each sample, bit for bit those of outputs='state', through a speed
    ramp and a fit change; the end states agree too."""
    values = dict(S.defaults(), rotor_model=rotor_name, spindle_acceleration_rpm_s=20000.0)
    rot = rotor_model(rotor_name, model)
    a = Integrator(values, model, rot, Log(), outputs='state')
    b = Integrator(values, model, rot, Log(), outputs='probe')
    assert b.columns == rot.probe_rows(a.station)
    for i in range(12):
        if i == 2:
            a.apply({'speed_rpm': 7000.0})
            b.apply({'speed_rpm': 7000.0})
        if i == 8:
            a.apply({'interference_um': 14.0})
            b.apply({'interference_um': 14.0})
        ba, bb = a.chunk(1, sync=True), b.chunk(1, sync=True)
        assert bb.states.shape == (ba.states.shape[0], 4) and bb.columns == b.columns
        assert np.array_equal(ba.states[:, list(b.columns)], bb.states)
        assert np.array_equal(a.y, b.y)
    with pytest.raises(ValueError, match="outputs='rows'"):
        Integrator(values, model, rot, Log(), outputs='rows')
