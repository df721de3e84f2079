"""Command-line hygiene (issue 9): fast --help, help on every option, --version, no ignored
options, missing files, strict JSON, run-time flags refused on both simulate paths."""

import argparse
import json
import math
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from spindle_sim import __version__
from spindle_sim.cli import _parser, main
from spindle_sim.cli.output import dumps, finite

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ('dask', 'distributed', 'scipy', 'numba', 'matplotlib', 'numpy', 'yaml')


def _env():
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join([str(ROOT)] + [p for p in [env.get('PYTHONPATH')] if p])
    return env


def strict_loads(text):
    def refuse(const):
        raise AssertionError(f'{const} in --json output')
    return json.loads(text, parse_constant=refuse)


# --- 1. --help without the heavy imports -----------------------------------------------------
def test_building_the_parser_imports_nothing_heavy():
    code = f"""
import contextlib, io, sys
from spindle_sim.cli import _parser, main
_parser()
for argv in (['--help'], ['fit-design', '--help'], ['simulate', '--help'], ['figures', '-h']):
    with contextlib.redirect_stdout(io.StringIO()):
        try:
            main(argv)
        except SystemExit:
            pass
print(','.join(m for m in {HEAVY!r} if m in sys.modules))
"""
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         env=_env(), check=True)
    assert out.stdout.strip() == ''


def test_simulate_loads_only_what_it_runs():
    """``simulate`` (the headless analysis) runs without the recorder's libraries, the plots'
    or the sweeps': no rosbags, mcap, matplotlib, dask; and the sweeps' modules stay out."""
    code = """
import contextlib, io, sys
from spindle_sim.cli import main
with contextlib.redirect_stdout(io.StringIO()):
    assert main(['simulate', '--rotor', 'lumped', '--duration-s', '0.05', '--json']) == 0
print(','.join(sorted(m for m in sys.modules if m.split('.')[0] in
                      ('rosbags', 'mcap', 'matplotlib', 'dask', 'distributed', 'rclpy')
                      or m.startswith('spindle_sim.features.sweeps.compute'))))
"""
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         env=_env(), check=True)
    assert out.stdout.strip() == ''


def _blas_threads(code, **env):
    e = _env()
    e.pop('OPENBLAS_NUM_THREADS', None)
    e.update(env)
    out = subprocess.run([sys.executable, '-c', code + '\nimport os\n'
                          'print(os.environ.get("OPENBLAS_NUM_THREADS"))'],
                         capture_output=True, text=True, env=e, check=True)
    return out.stdout.split()[-1]


@pytest.mark.parametrize('program', [
    'import sys\nsys.argv = ["spindle-sim", "--version"]\nfrom spindle_sim.cli import main\n'
    'try:\n    main()\nexcept SystemExit:\n    pass',
    'from spindle_sim.ros import entry\nentry._quiet(lambda signum: 0)'])
def test_programs_run_blas_on_one_thread_unless_told(program):
    """As programs, spindle-sim and the node's entry points set OPENBLAS_NUM_THREADS=1 (before
    numpy loads) unless the user set it; main(argv) called in a process leaves it alone."""
    assert _blas_threads(program) == '1'
    assert _blas_threads(program, OPENBLAS_NUM_THREADS='3') == '3'
    assert _blas_threads('from spindle_sim.cli import main\ntry:\n    main(["--version"])\n'
                         'except SystemExit:\n    pass') == 'None'


def test_design_cli_constants_are_the_runners_and_recommends():
    from spindle_sim.features.design import cli as dcli
    from spindle_sim.features.design import recommend, runner
    assert dcli.DEFAULT_BATCH_SECONDS == runner.DEFAULT_BATCH_SECONDS
    assert dcli.METRICS == tuple(recommend.METRICS)


# --- 2. help text on every option ----------------------------------------------------------
def _walk(parser, name):
    """(parser name, option) for every action without help, in ``parser`` and its subparsers."""
    missing = []
    for action in parser._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        if isinstance(action, argparse._SubParsersAction):
            helped = {a.dest for a in action._choices_actions if a.help}
            for sub_name, sub in action.choices.items():
                if sub_name not in helped:
                    missing.append((name, sub_name))
                missing += _walk(sub, f'{name} {sub_name}')
            continue
        if not action.help or action.help == argparse.SUPPRESS:
            missing.append((name, '/'.join(action.option_strings) or action.dest))
    return missing


def _node_parser(monkeypatch):
    """The parser spindle_node's main builds, caught before it parses (node.py is not ours)."""
    pytest.importorskip('rclpy')
    from spindle_sim.ros import node
    caught = []

    def catch(self, args=None, namespace=None):
        caught.append(self)
        raise SystemExit(0)
    monkeypatch.setattr(argparse.ArgumentParser, 'parse_args', catch)
    with pytest.raises(SystemExit):
        node.main(['spindle_node'])
    monkeypatch.undo()
    return caught[0]


def test_walk_finds_an_option_without_help():
    p = argparse.ArgumentParser(prog='x')
    sub = p.add_subparsers()
    s = sub.add_parser('cmd')
    s.add_argument('--quiet', action='store_true')
    assert _walk(p, 'x') == [('x', 'cmd'), ('x cmd', '--quiet')]


def test_every_option_has_help(monkeypatch):
    parsers = [(_parser(), 'spindle-sim')]
    pytest.importorskip('rclpy')
    from spindle_sim.ros.replay import _parser as replay_parser
    parsers += [(replay_parser(), 'spindle_replay'), (_node_parser(monkeypatch), 'spindle_node')]
    missing = [m for p, name in parsers for m in _walk(p, name)]
    assert missing == []


def test_replay_help_has_no_rest_markup():
    pytest.importorskip('rclpy')
    from spindle_sim.ros.replay import _parser as replay_parser
    text = replay_parser().format_help()
    assert '``' not in text and ':mod:' not in text and ':func:' not in text
    assert ':class:' not in text and 'Republish a recording' in text


# --- 3. --version -----------------------------------------------------------------------------
def test_version(capsys):
    with pytest.raises(SystemExit) as e:
        main(['--version'])
    assert e.value.code == 0
    assert capsys.readouterr().out.strip() == f'spindle-sim {__version__}'
    with pytest.raises(SystemExit):
        main(['mcap-recover', '--version'])
    assert capsys.readouterr().out.strip() == f'spindle-sim mcap-recover {__version__}'
    pytest.importorskip('rclpy')
    from spindle_sim.ros.replay import main as replay_main
    with pytest.raises(SystemExit) as e:
        replay_main(['spindle_replay', '--version'])
    assert e.value.code == 0
    assert capsys.readouterr().out.strip() == f'spindle_replay {__version__}'


# --- 4. no option accepted and ignored -------------------------------------------------------
@pytest.mark.parametrize('argv', [
    ['bifurcation', '--speed-rpm', '5000'],
    ['poincare', '--threads', '2'],
    ['poincare', '--no-progress'],
    ['analyze', 'x.csv', '--config', 'y.yaml'],
    ['compare', 'a.csv', 'b.csv', '--config', 'y.yaml'],
])
def test_options_a_command_does_not_read_are_refused(argv, capsys):
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2
    assert 'unrecognized arguments' in capsys.readouterr().err


@pytest.mark.parametrize('argv, flag', [
    (['simulate', '--compression', 'zstd'], '--compression applies only with --out'),
    (['simulate', '--ideal-vibrometer'], '--ideal-vibrometer applies only with --out'),
    (['simulate', '--out', 'X', '--transient-s', '0.1'], '--transient-s does not apply'),
    (['simulate', '--out', 'X', '--data', 'd.csv'], '--data does not apply'),
    (['simulate', '--out', 'X', '--output', 'p.png'], '--output does not apply'),
    (['spectrum', '--fmax-hz', '500'], '--fmax-hz applies only with --output'),
])
def test_options_the_chosen_path_ignores_are_refused(argv, flag, tmp_path, capsys):
    argv = [str(tmp_path / 'x.mcap') if a == 'X' else a for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f'spindle-sim {argv[0]}: error: {flag}') and err.count('\n') == 1
    assert not (tmp_path / 'x.mcap').exists()


def test_replay_refuses_measured_flags_for_a_recording(tmp_path, capsys):
    pytest.importorskip('rclpy')
    from spindle_sim.ros.replay import main as replay_main
    rec = tmp_path / 'r.mcap'
    rec.write_bytes(b'')
    for flags in (['--unit', 'um'], ['--block-samples', '10'], ['--topic', '/x'],
                  ['--scale-um-per-v', '2']):
        assert replay_main(['spindle_replay', str(rec), *flags]) == 2
        assert f'{flags[0]} applies only to measured records' in capsys.readouterr().err
    assert replay_main(['spindle_replay', str(rec), '--rate', 'nan']) == 2
    assert 'rate=nan is outside the allowed range 0.001 to 1000' in capsys.readouterr().err


# --- 5. a missing input file: exit 1, one line naming it -------------------------------------
def _missing(tmp_path):
    return str(tmp_path / 'nowhere' / 'missing')


@pytest.mark.parametrize('argv', [
    ['analyze', 'M.csv'],
    ['analyze', 'M.mcap'],
    ['compare', 'M.mcap', 'M.csv'],
    ['mcap-recover', 'M.mcap', 'OUT.mcap'],
    ['stiffness', '--config', 'M.yaml', '--speed-rpm', '0', '--clearance-um', '0',
     '--interference-um', '2'],
    ['simulate', '--config', 'M.yaml'],
])
def test_missing_input_file(argv, tmp_path, capsys):
    argv = [a.replace('M.', _missing(tmp_path) + '.').replace('OUT', str(tmp_path / 'out'))
            for a in argv]
    assert main(argv) == 1
    err = capsys.readouterr().err
    path = next(a for a in argv if 'missing' in a)
    assert err.count('\n') == 1 and 'Traceback' not in err and "'" not in err
    assert err.startswith(f'spindle-sim {argv[0]}: error: {path}: ')


def test_missing_file_in_a_fresh_process_has_no_traceback(tmp_path):
    out = subprocess.run([sys.executable, '-m', 'spindle_sim.cli', 'analyze',
                          _missing(tmp_path) + '.csv'], capture_output=True, text=True,
                         env=_env())
    assert out.returncode == 1
    assert out.stderr == f'spindle-sim analyze: error: {_missing(tmp_path)}.csv: no such file\n'


def test_replay_missing_file(tmp_path, capsys):
    pytest.importorskip('rclpy')
    from spindle_sim.ros.replay import main as replay_main
    for ext in ('.mcap', '.csv'):
        path = _missing(tmp_path) + ext
        assert replay_main(['spindle_replay', path]) == 1
        err = capsys.readouterr().err
        assert err.startswith(f'spindle_replay: error: {path}: ') and err.count('\n') == 1


# --- 6. --json never prints NaN / Infinity ---------------------------------------------------
def test_finite_helper():
    value = {'a': math.nan, 'b': [1.0, math.inf, (np.float64(-np.inf), np.float32(2.5))],
             'c': {'d': np.array([1.0, np.nan]), 'e': np.int64(3), 'f': np.bool_(True)},
             'g': None, 'h': 'nan', np.float64(1.5): 0}
    assert finite(value) == {'a': None, 'b': [1.0, None, [None, 2.5]],
                             'c': {'d': [1.0, None], 'e': 3, 'f': True}, 'g': None,
                             'h': 'nan', 1.5: 0}
    text = dumps(value)
    assert 'NaN' not in text and 'Infinity' not in text
    assert strict_loads(text)['b'] == [1.0, None, [None, 2.5]]


def test_json_output_of_a_nan_case_is_strict(monkeypatch, capsys):
    from spindle_sim.core import clearance
    real = clearance.outer_ring_state

    def diverged(*a, **k):                     # a case whose stiffness came out NaN
        return replace(real(*a, **k), stiffness=np.float64(np.nan))
    monkeypatch.setattr(clearance, 'outer_ring_state', diverged)
    assert main(['stiffness', '--bearing', '7009C', '--speed-rpm', '10000', '--clearance-um',
                 '4', '--interference-um', '10', '--json']) == 0
    out = strict_loads(capsys.readouterr().out)
    assert out['outer_ring'][0]['stiffness_n_per_m'] is None
    assert out['outer_ring'][0]['support_stiffness_n_per_m'] is None
    assert out['inner_ring'][0]['stiffness_n_per_m'] > 0


# --- 8. run-time flags: one validator on both simulate paths ---------------------------------
BAD_RUNS = [
    (['--step-s', '0'], 'step_s=0.0 is outside the allowed range 1e-06 to 0.001 s'),
    (['--step-s', 'nan'], 'step_s=nan is outside the allowed range'),
    (['--duration-s', 'inf'], 'duration_s=inf is outside the allowed range 1e-06 to 3600 s'),
    (['--duration-s', '-1'], 'duration_s=-1.0 is outside the allowed range 1e-06 to 3600 s'),
    (['--transient-s', '-1'], 'transient_s=-1.0 is outside the allowed range 0 to 1 s'),
    (['--transient-s', 'nan'], 'transient_s=nan is outside the allowed range 0 to 1 s'),
    (['--transient-s', '1'], 'transient_s=1.0 is outside the allowed range 0 to below '
                             'duration_s=1 s'),
]


@pytest.mark.parametrize('out', [False, True], ids=['analysis', 'mcap'])
@pytest.mark.parametrize('flags, message', BAD_RUNS, ids=[' '.join(f) for f, _ in BAD_RUNS])
def test_bad_run_flags_on_both_simulate_paths(flags, message, out, tmp_path, capsys):
    mcap = tmp_path / 'x.mcap'
    argv = ['simulate', *flags] + (['--out', str(mcap)] if out else [])
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f'spindle-sim simulate: error: {message}') and err.count('\n') == 1
    assert not mcap.exists()


def test_bad_run_flags_in_a_fresh_process_have_no_traceback(tmp_path):
    for flags in (['--step-s', '0'], ['--duration-s', 'inf']):
        out = subprocess.run([sys.executable, '-m', 'spindle_sim.cli', 'simulate', '--out',
                              str(tmp_path / 'x.mcap'), *flags], capture_output=True,
                             text=True, env=_env())
        assert out.returncode == 2 and 'Traceback' not in out.stderr
        assert out.stderr.startswith('spindle-sim simulate: error: ')


def test_validate_run():
    from spindle_sim.core.params import validate_run
    assert validate_run(1.0) == 0.2
    assert validate_run(0.1) == pytest.approx(0.05)
    assert validate_run(1.0, 0.0, 1e-5, 10000) == 0.0
    with pytest.raises(ValueError, match='step_s=0.0005 is outside the allowed range 1e-06 to '
                                         'duration_s=0.0001 s'):
        validate_run(1e-4, None, 5e-4)
    with pytest.raises(ValueError, match='at least 0.08 s'):
        validate_run(0.05, None, 1e-5, 1500)


@pytest.mark.parametrize('argv, message', [
    (['poincare', '--step-s', 'nan'], 'step_s=nan is outside the allowed range'),
    (['bifurcation', '--step-s=-1e-5', '--speeds', '2'], 'step_s=-1e-05 is outside'),
    (['bifurcation', '--speed-min-rpm', 'nan'], 'speed_rpm=nan is outside'),
    (['fitmap', '--unbalance-gmm', 'inf'], 'unbalance_gmm=inf is outside'),
    (['spectrum', '--output', 'X.png', '--fmax-hz', 'nan'], 'fmax_hz=nan is outside'),
    (['fit-design', '--batch-seconds', 'nan'], 'batch_seconds=nan is outside'),
    (['fit-design', '--bands', '0'], 'bands=0 is outside the allowed range 1 to 100'),
    (['fit-design', '--tolerance', 'inf'], '--tolerance=inf'),
    (['fit-design', '--preload-n', 'nan'], 'preload_n=nan is outside'),
    (['analyze', 'X.csv', '--t-start-s', 'nan'], 't_start_s=nan is outside'),
    (['analyze', 'X.csv', '--duration-s', '-1'], 'duration_s=-1.0 is outside'),
])
def test_other_non_finite_or_negative_flags_are_refused(argv, message, tmp_path, capsys):
    csv = tmp_path / 'X.csv'
    csv.write_text('t,x\n' + ''.join(f'{i * 1e-4},{math.sin(i / 10)}\n' for i in range(100)))
    argv = [str(tmp_path / a) if a.startswith('X.') else a for a in argv]
    if argv[0] == 'fit-design':
        argv += ['--output', str(tmp_path / 'fd'), '--no-progress']
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f'spindle-sim {argv[0]}: error: ') and message in err
    assert err.count('\n') == 1 and 'np.float64' not in err


# --- 7. spindle_replay says what it replays ---------------------------------------------------
def test_replay_start_up_line(tmp_path):
    pytest.importorskip('rclpy')
    from test_replay import BLOCKS, _recording
    path = tmp_path / 'rec.mcap'
    _recording(path)
    code = ('import sys; from spindle_sim.ros.replay import main; '
            'sys.exit(main(["spindle_replay", sys.argv[1], "--rate", "50"]))')
    out = subprocess.run([sys.executable, '-c', code, str(path)], capture_output=True,
                         text=True, env=_env(), timeout=60)
    assert out.returncode == 0, out.stderr
    assert (f'replaying {path}: {2 * BLOCKS} messages on 2 topics (/clock, '
            '/vibrometer/displacement) over 0.200 s at rate 50x') in out.stderr


def test_check_range_shows_numpy_values_as_numbers():
    from spindle_sim.core.params import check_range
    with pytest.raises(ValueError) as e:
        check_range('speed_rpm', np.float64(30000.0))
    assert str(e.value) == 'speed_rpm=30000.0 is outside the allowed range 0 to 24000 rpm'
    with pytest.raises(ValueError, match=r'^threads=99 is outside the allowed range 1 to 8$'):
        check_range('threads', np.int64(99), 1, 8, '')


def test_a_broken_config_is_one_line(tmp_path, capsys):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('spindle: [1, 2\n')
    empty = tmp_path / 'empty.yaml'
    empty.write_text('materials: {}\n')
    for path, what in ((bad, 'not valid YAML'), (empty, 'missing or malformed entry')):
        assert main(['stiffness', '--config', str(path)]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f'spindle-sim stiffness: error: {path}: {what}')
        assert err.count('\n') == 1
