"""fit-design: grids and their errors, per-point independence of batching, the 1X method, the
local and Dask paths (identical tables, a killed worker), resuming, the recommendation, the CLI.
"""

import argparse
import json
import math
import os

import numpy as np
import pytest

from spindle_sim.features.design import grid as gr
from spindle_sim.features.design import recommend as rc
from spindle_sim.features.design import runner
from spindle_sim.features.design.cli import add_parser
from spindle_sim.features.design.store import ResultStore, fingerprint, read_rows, rows_to_csv

FAST = runner.Settings(n_rev=120, n_skip=60, tail_revs=4)
# 18 points, ~0.4 core-seconds: period-1 at 4000 rpm, period-n and chaotic points above
SMALL = dict(speed_rpm=(4000, 20000, 8000), clearance_um=(0, 8, 4), interference_um=(2, 12, 10))
BATCH_S = 0.03          # about a dozen batches


def small_grid():
    return gr.from_ranges(**SMALL)


def parse(*argv):
    ap = argparse.ArgumentParser(prog='spindle-sim')
    sub = ap.add_subparsers(dest='command', required=True)
    add_parser(sub)
    return ap.parse_args(['fit-design', *argv])


def run_local(model, directory, settings=FAST, **kw):
    store = ResultStore(directory, fingerprint(model, settings))
    stats = runner.run_design(model, small_grid(), settings, store, **kw)
    return store, stats


@pytest.fixture(scope='module')
def local_table(tmp_path_factory, model):
    d = tmp_path_factory.mktemp('local')
    store, stats = run_local(model, d, batch_seconds=BATCH_S)
    assert stats.computed == small_grid().size and stats.batches > 1
    return rows_to_csv(store.table(small_grid()))


# --- grids ------------------------------------------------------------------------------------
def test_default_grid_is_the_issues():
    g = gr.from_ranges()
    assert g.clearances_um == tuple(float(c) for c in range(13))
    assert g.interferences_um == tuple(float(i) for i in range(2, 23, 2))
    assert g.speeds_rpm[0] == 1000 and g.speeds_rpm[-1] == 20000
    assert g.shape == (39, 13, 11) and g.size == 5577


def test_frange_has_no_drift_and_includes_stop():
    assert gr.frange(0, 1, 0.1)[-1] == 1.0
    assert gr.frange(0, 1, 0.1)[3] == 0.3
    assert len(gr.frange(2, 22, 2)) == 11


@pytest.mark.parametrize('kw, flag, reason', [
    ({'clearance_um': (-1, 4, 1)}, '--clearance-um', 'outside the allowed range'),
    ({'speed_rpm': (20000, 1000, 500)}, '--speed-rpm', 'reversed range'),
    ({'interference_um': (0, 40, 2)}, '--interference-um', 'outside the allowed range 0 to 30'),
    ({'speed_rpm': (1000, 30000, 1000)}, '--speed-rpm', 'outside the allowed range'),
    ({'speed_rpm': (0, 1000, 500)}, '--speed-rpm', 'must be > 0'),
    ({'clearance_um': (0, 4, 0)}, '--clearance-um', 'step must be > 0'),
    ({'clearance_um': (0, 4, -1)}, '--clearance-um', 'step must be > 0'),
    ({'interference_um': (2, float('nan'), 1)}, '--interference-um', 'not finite'),
])
def test_bad_grids_are_refused_naming_the_flag(kw, flag, reason):
    with pytest.raises(ValueError) as e:
        gr.from_ranges(**kw)
    assert flag in str(e.value) and reason in str(e.value)


def test_empty_and_unsorted_value_lists_are_refused():
    with pytest.raises(ValueError, match='--clearance-um: empty grid'):
        gr.Grid((1000.0,), (), (2.0,))
    with pytest.raises(ValueError, match='--interference-um: values must be strictly'):
        gr.Grid((1000.0,), (1.0,), (4.0, 2.0))


def test_cli_refuses_bad_grid_before_running(tmp_path):
    args = parse('--clearance-um', '0', '-4', '1', '--output', str(tmp_path / 'x'))
    with pytest.raises(ValueError, match='--clearance-um 0 -4 1: reversed range'):
        args.func(args)
    args = parse('--revs', '30', '--transient-revs', '20', '--output', str(tmp_path / 'x'))
    with pytest.raises(ValueError, match='--revs=30 with --transient-revs=20'):
        args.func(args)
    assert not (tmp_path / 'x').exists()


# --- batches ----------------------------------------------------------------------------------
def test_batches_cover_every_point_once_costliest_first():
    g = gr.from_ranges(speed_rpm=(1000, 20000, 1000))
    pts = g.points()
    batches = runner.make_batches(pts, runner.Settings(), batch_seconds=4.0)
    flat = [p for b in batches for p in b]
    assert sorted(flat) == sorted(gr.point_key(p) for p in pts)
    costs = [sum(runner.point_cost(p, runner.Settings()) for p in b) for b in batches]
    assert {p[0] for p in batches[0]} == {1000.0}           # the slowest speed starts first
    assert min(costs[:-1]) >= 4.0 * 0.99        # only the last one may be short
    # more workers: smaller batches, still every point once
    many = runner.make_batches(pts, runner.Settings(), batch_seconds=4.0, workers=64)
    assert len(many) > len(batches)
    assert sorted(p for b in many for p in b) == sorted(flat)


def test_batching_does_not_change_any_number(model):
    pts = [(20000, 6, 10), (20000, 7, 10), (20000, 6, 12), (15000, 6, 10)]
    together = runner.evaluate_batch(model, pts, FAST)
    alone = [runner.evaluate_batch(model, [p], FAST)[0] for p in reversed(pts)][::-1]
    assert rows_to_csv(together) == rows_to_csv(alone)
    assert any(r['motion'] != 'period-1' for r in together)


def test_point_equals_the_single_point_sweep(model):
    """A table row is what `spindle-sim poincare` computes for that point alone."""
    from spindle_sim.core.analysis import sweep
    from spindle_sim.core.params import validate_inputs
    row = runner.evaluate_batch(model, [(20000, 6, 10), (20000, 2, 10)], FAST)[0]
    res = sweep(model, [validate_inputs(20000, 6, 10)], n_rev=120, n_skip=60, threads=1)
    assert row['max_abs_x_um'] == float(res.max_amplitude('x_r')[0] * 1e6)
    assert row['zero_peak_y_um'] == pytest.approx(float(res.zero_peak('y')[0] * 1e6), rel=1e-12)
    assert row['motion'] == res.motions[0].kind


def test_one_x_matches_a_steady_run(model):
    from spindle_sim.core.analysis import steady_run
    from spindle_sim.core.params import validate_inputs
    # compare where the orbit has settled (this point still settles at 0.6 s: the two kernels'
    # rounding then shows at 0.3 %)
    s = runner.Settings(n_rev=240, n_skip=200, tail_revs=8)
    row = runner.evaluate_batch(model, [(10000, 10, 10)], s)[0]
    assert row['motion'] == 'period-1' and row['tail_revs'] == 8
    run = steady_run(model, validate_inputs(10000, 10, 10), duration=1.5, transient=1.4)
    assert row['amp_1x_x_um'] == pytest.approx(run.summary['harmonics_x'][1.0] * 1e6, rel=1e-4)
    assert row['amp_1x_y_um'] == pytest.approx(run.summary['harmonics_y'][1.0] * 1e6, rel=1e-3)
    assert row['amp_1x_x_um'] == pytest.approx(8.59, abs=0.05)      # MODEL.md, Fig. 14a


def test_tail_is_a_whole_number_of_periods():
    from spindle_sim.core.analysis import Motion
    assert runner.tail_revolutions(Motion('period-3', 3, False, 0, 0), 8) == 9
    assert runner.tail_revolutions(Motion('period-2', 2, False, 0, 0), 8) == 8
    assert runner.tail_revolutions(Motion('quasi-periodic/chaotic', None, False, 0, 0), 8) == 8


# --- local and Dask ---------------------------------------------------------------------------
@pytest.fixture(scope='module')
def cluster():
    distributed = pytest.importorskip('distributed')
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host='127.0.0.1', dashboard_address=None,
                                  worker_dashboard_address=None, silence_logs=40) as c:
        with distributed.Client(c, set_as_default=False) as client:
            client.wait_for_workers(2, timeout=60)
            yield c, client


def test_dask_and_local_tables_are_identical(model, tmp_path, cluster, local_table):
    _, client = cluster
    store = ResultStore(tmp_path, fingerprint(model, FAST))
    stats = runner.run_design(model, small_grid(), FAST, store, client=client,
                              batch_seconds=BATCH_S)
    assert stats.computed == small_grid().size and stats.batches > 2 and stats.workers == 2
    assert rows_to_csv(store.table(small_grid())) == local_table


def test_killed_worker_tasks_are_rerun(model, tmp_path, cluster, local_table):
    _, client = cluster
    before = set(client.scheduler_info()['workers'])
    killed = []

    async def die_soon():                 # the worker process exits 50 ms after replying
        import asyncio
        import os
        asyncio.get_running_loop().call_later(0.05, os._exit, 1)

    def kill_one(n):
        if killed:
            return
        busy = [w for w, keys in client.processing().items() if keys]
        if busy:
            killed.append(busy[0])
            client.run(die_soon, workers=[busy[0]])

    store = ResultStore(tmp_path, fingerprint(model, FAST))
    stats = runner.run_design(model, small_grid(), FAST, store, client=client,
                              batch_seconds=BATCH_S, progress=kill_one)
    assert killed, 'no worker was busy when the first batch came back'
    assert stats.computed == small_grid().size
    assert rows_to_csv(store.table(small_grid())) == local_table
    client.wait_for_workers(2, timeout=60)          # the nanny brought a new one up
    after = set(client.scheduler_info()['workers'])
    assert killed[0] in before and killed[0] not in after


def test_bad_scheduler_address_is_a_value_error(model, tmp_path):
    store = ResultStore(tmp_path, fingerprint(model, FAST))
    with pytest.raises(ValueError, match='--scheduler.*tcp://host:port'):
        runner.run_design(model, small_grid(), FAST, store, scheduler='localhost:1')
    with pytest.raises(ValueError, match='--scheduler=tcp://127.0.0.1:1: cannot connect'):
        runner.run_design(model, small_grid(), FAST, store, scheduler='tcp://127.0.0.1:1',
                          timeout_s=1)


# --- resuming ---------------------------------------------------------------------------------
def test_resume_recomputes_nothing_finished(model, tmp_path, monkeypatch, local_table):
    computed = []
    real = runner.evaluate_batch

    def counting(model_, points, settings, threads=None):
        computed.extend(points)
        return real(model_, points, settings, threads)
    monkeypatch.setattr(runner, 'evaluate_batch', counting)

    def interrupt(n):
        raise KeyboardInterrupt
    (tmp_path / 'points').mkdir()
    (tmp_path / 'points' / 'half-written.csv.123.tmp').write_text('speed_rpm,clear')
    with pytest.raises(KeyboardInterrupt):
        run_local(model, tmp_path, batch_seconds=BATCH_S, progress=interrupt)
    first = list(computed)
    assert 0 < len(first) < small_grid().size
    assert not list((tmp_path / 'points').glob('*.tmp'))
    computed.clear()
    store, stats = run_local(model, tmp_path, batch_seconds=BATCH_S)
    assert stats.reused == len(first) and stats.computed == small_grid().size - len(first)
    assert not set(computed) & set(first) and len(computed) == stats.computed
    assert rows_to_csv(store.table(small_grid())) == local_table
    computed.clear()
    _, stats = run_local(model, tmp_path)
    assert computed == [] and stats.computed == 0 and stats.reused == small_grid().size


def test_store_refuses_other_settings(model, tmp_path):
    ResultStore(tmp_path, fingerprint(model, FAST))
    other = runner.Settings(n_rev=80, n_skip=60, tail_revs=4)
    with pytest.raises(ValueError, match='--output .*settings.n_rev'):
        ResultStore(tmp_path, fingerprint(model, other))
    ResultStore(tmp_path, fingerprint(model, other), fresh=True)


def test_rows_round_trip_exactly():
    row = {'speed_rpm': 1000.0, 'clearance_um': 0.1, 'interference_um': 2.0,
           'motion': 'diverged', 'period': None, 'unsure': True, 'status': 2,
           'max_abs_x_um': math.nan, 'max_abs_y_um': 1 / 3, 'p2p_x_um': 1e-300,
           'p2p_y_um': 0.0, 'zero_peak_x_um': math.nan, 'zero_peak_y_um': 0.5,
           'amp_1x_x_um': math.nan, 'amp_1x_y_um': 2.5, 'tail_revs': 0}
    back = read_rows(rows_to_csv([row]))[0]
    assert rows_to_csv([back]) == rows_to_csv([row])
    assert back['max_abs_y_um'] == 1 / 3 and back['period'] is None and back['unsure'] is True


# --- recommendation ---------------------------------------------------------------------------
def synthetic(f, diverge=None):
    g = gr.from_ranges(speed_rpm=(1000, 3000, 1000), clearance_um=(0, 12, 1),
                       interference_um=(2, 22, 2))
    rows = []
    for n, c, i in g.points():
        a = f(n, c, i)
        bad = diverge is not None and diverge(n, c, i)
        rows.append({'speed_rpm': n, 'clearance_um': c, 'interference_um': i,
                     'motion': 'diverged' if bad else 'period-1', 'period': None if bad else 1,
                     'unsure': False, 'status': 2 if bad else 0,
                     'max_abs_x_um': math.nan if bad else a, 'max_abs_y_um': a + c,
                     'p2p_x_um': a, 'p2p_y_um': a, 'zero_peak_x_um': a / 2,
                     'zero_peak_y_um': a / 2, 'amp_1x_x_um': a, 'amp_1x_y_um': a,
                     'tail_revs': 8})
    return rc.build_maps(g, rows)


def test_recommendation_finds_the_flat_bottom():
    maps = synthetic(lambda n, c, i: 1 + 0.1 * (c - 5) ** 2 * n / 1000 + 0.001 * i)
    rec = rc.recommend(maps, window_clearance_um=2, window_interference_um=4)
    assert rec['recommended']['clearance_um'] == [4.0, 6.0]
    assert rec['recommended']['interference_um'] == [2.0, 6.0]
    assert rec['recommended']['worst_case_speed_rpm'] == 3000
    assert rec['paper_window']['clearance_um'] == [4.0, 6.0]
    assert 'smallest S among windows with A within 10 %' in rec['criterion']
    s = rc.fit_sensitivity(maps)
    assert s['clearance_to_interference_ratio'] > 100


def test_recommendation_avoids_diverged_points_and_honours_min_clearance():
    maps = synthetic(lambda n, c, i: 1 + 0.2 * c, diverge=lambda n, c, i: c == 1 and i == 2)
    rec = rc.recommend(maps, window_clearance_um=2, window_interference_um=4)
    w = rec['recommended']
    assert w['clearance_um'] == [0.0, 2.0] and w['interference_um'][0] >= 4.0
    rec = rc.recommend(maps, min_clearance_um=3)
    assert rec['recommended']['clearance_um'][0] >= 3
    with pytest.raises(ValueError, match='--window-clearance-um'):
        rc.recommend(maps, window_clearance_um=-1)


# --- command line -----------------------------------------------------------------------------
def test_cli_end_to_end_json_csv_pngs_and_resume(tmp_path, capsys):
    out = tmp_path / 'fd'
    argv = ['--speed-rpm', '6000', '12000', '6000', '--clearance-um', '2', '6', '2',
            '--interference-um', '4', '8', '4', '--revs', '60', '--transient-revs', '30',
            '--tail-revs', '4', '--output', str(out), '--json', '--no-progress']
    args = parse(*argv)
    assert args.func(args) == 0
    s = json.loads(capsys.readouterr().out)
    assert s['grid']['points'] == 12 and s['run']['computed'] == 12
    assert s['recommendation']['recommended']['clearance_um'][1] - \
        s['recommendation']['recommended']['clearance_um'][0] == 2
    assert 'criterion' in s['recommendation'] and 'paper_window' in s['recommendation']
    for f in s['files']:
        assert os.path.getsize(f) > 0
    names = {os.path.basename(f) for f in s['files']}
    assert {'fit_design.csv', 'heatmaps.png', 'amplitude_vs_clearance.png',
            'amplitude_vs_interference.png', 'sensitivity.png', 'recommendation.png',
            'motion.png'} <= names
    table = read_rows((out / 'fit_design.csv').read_text())
    assert len(table) == 12 and all(np.isfinite(r['amp_1x_x_um']) for r in table)
    assert json.loads((out / 'summary.json').read_text())['grid']['points'] == 12
    args = parse(*argv, '--no-plots')
    assert args.func(args) == 0
    s = json.loads(capsys.readouterr().out)
    assert s['run']['computed'] == 0 and s['run']['reused'] == 12


def test_fit_design_runs_on_the_flexible_rotor_at_a_chosen_station(model):
    """The same batch function on the flexible rotor: amplitudes at the station asked for."""
    import dataclasses
    flex = dataclasses.replace(FAST, rotor='flexible')
    end = runner.evaluate_batch(model, [(8000, 4, 10)], flex)[0]
    motor = runner.evaluate_batch(
        model, [(8000, 4, 10)], dataclasses.replace(flex, probe_station='motor_rotor'))[0]
    lumped = runner.evaluate_batch(model, [(8000, 4, 10)], FAST)[0]
    for row in (end, motor, lumped):
        assert row['motion'] != 'diverged' and row['amp_1x_x_um'] > 0
    # 8000 rpm, near the rotor-on-rings mode: the motor rotor whirls more than the shaft end
    assert motor['amp_1x_x_um'] > 1.1 * end['amp_1x_x_um']
    assert end['amp_1x_y_um'] != pytest.approx(lumped['amp_1x_y_um'], rel=0.2)
    with pytest.raises(ValueError, match='probe_station'):
        dataclasses.replace(flex, probe_station='nowhere')


def test_a_table_of_an_older_format_is_refused_by_name():
    """Tables written before the zero_peak columns do not read back as rows without them."""
    old = 'speed_rpm,clearance_um,interference_um\n1000.0,4.0,10.0\n'
    with pytest.raises(ValueError, match='zero_peak_x_um.*older version'):
        read_rows(old)
