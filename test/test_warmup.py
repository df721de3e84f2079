"""spindle_sim.warmup compiles every cached numba kernel the node, the headless recorder, the CLI
and the sweeps use, with the argument types they use (else their first call compiles again).

Checked in a fresh interpreter with an empty cache of its own (NUMBA_CACHE_DIR, as after an
install; ~15-40 s): after warmup every cached kernel has compiled a signature, and the real paths
run afterwards (the engine's threads as the node runs them, ``spindle-sim simulate`` with and
without ``--out``, a
bifurcation sweep, a fit-design batch) add none.
"""

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHECK = r"""
import contextlib, importlib, io, os, tempfile, time
from numba.core.dispatcher import Dispatcher

MODULES = ('spindle_sim.core.clearance', 'spindle_sim.core.dynamics',
           'spindle_sim.core.flexible.kernels', 'spindle_sim.core.flexible.exponential',
           'spindle_sim.core.readout')
UNUSED = {'spindle_sim.core.dynamics.rhs_at',        # tests and benchmarks only
          'spindle_sim.core.flexible.kernels._rhs_at'}


def kernels():
    out = {}
    for m in MODULES:
        for name, obj in vars(importlib.import_module(m)).items():
            if (isinstance(obj, Dispatcher) and obj.py_func.__module__ == m
                    and type(obj._cache).__name__ != 'NullCache'
                    and obj.targetoptions.get('inline') != 'always'):
                out[f'{m}.{name}'] = obj
    return out


def signatures():
    return {k: {str(s) for s in d.signatures} for k, d in kernels().items()}


from spindle_sim import warmup
warmup.warm()
after = signatures()
assert len(after) >= 9, sorted(after)
missing = sorted(k for k, s in after.items() if not s and k not in UNUSED)
assert not missing, f'not warmed: {missing}'
# the kernels with an optional force: compiled for None (no defect) and for a force array
for name, arg in (('spindle_sim.core.dynamics.rk4_block_nogil', 13),
                  ('spindle_sim.core.flexible.kernels.rk4_block', 16),
                  ('spindle_sim.core.flexible.exponential.exp_block', 22)):
    kinds = {str(s[arg]).split('(')[0] for s in kernels()[name].signatures}
    assert 'array' in kinds and kinds & {'none', 'omitted'}, (name, kinds)

# the real paths
from spindle_sim import cli
from spindle_sim.core import analysis
from spindle_sim.core.params import load_model, validate_inputs
from spindle_sim.features.design.runner import Settings, evaluate_batch
from spindle_sim.engine import settings as S
from spindle_sim.engine.pipeline import Simulation

model = load_model()
with tempfile.TemporaryDirectory() as d, contextlib.redirect_stdout(io.StringIO()):
    base = ['simulate', '--speed-rpm', '8000', '--clearance-um', '3', '--interference-um', '6',
            '--duration-s', '0.05', '--json']
    assert cli.main(base + ['--transient-s', '0.01']) == 0
    assert cli.main(base + ['--out', os.path.join(d, 'r.mcap')]) == 0
analysis.bifurcation(model, validate_inputs(9000, 3, 8), [9000, 9500, 11000], n_rev=20,
                     n_skip=1)
evaluate_batch(model, [(12000.0, 1.0, 4.0)], Settings(n_rev=20, n_skip=1, tail_revs=2))


class Sink:
    def __init__(self):
        self.clocks = 0

    def write(self, key, data, ns):
        self.clocks += key == 'clock'

    def ok(self):
        return True


class Log:
    def __getattr__(self, name):
        return lambda *a, **k: None


sink = Sink()
sim = Simulation(dict(S.defaults(), real_time_factor=0.0), model, sink, Log())
sim.start()
end = time.monotonic() + 60.0
while sink.clocks < 20 and time.monotonic() < end:
    time.sleep(0.01)
assert sink.clocks >= 20, sink.clocks
sim.apply({'speed_rpm': 6500.0})                   # a ramp: the RK4 block with alpha != 0
end = time.monotonic() + 60.0
while sim.speed_rpm < 6100.0 and time.monotonic() < end:
    time.sleep(0.01)
sim.stop()
assert sim.speed_rpm >= 6100.0, sim.speed_rpm
later = signatures()
new = {k: sorted(later[k] - after[k]) for k in later if later[k] - after[k]}
assert not new, f'first called after warmup (other argument types): {new}'
print('ok', len(after))
"""


def test_warmup_covers_every_kernel_the_programs_use(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(ROOT), NUMBA_CACHE_DIR=str(tmp_path / 'numba'),
               ROS_DOMAIN_ID=str((int(os.environ.get('ROS_DOMAIN_ID', '0')) + 37) % 100 + 1))
    r = subprocess.run([sys.executable, '-c', CHECK], cwd=tmp_path, env=env,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert r.stdout.split()[-2] == 'ok'


def test_warmup_main_logs_before_and_after(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    r = subprocess.run([sys.executable, '-m', 'spindle_sim.warmup'], cwd=tmp_path, env=env,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    assert r.stdout == ''
    lines = r.stderr.strip().splitlines()
    assert 'compiling the integrator' in lines[0] and 'first start only' in lines[0]
    assert lines[-1].startswith('spindle_sim.warmup: ready in ')
    assert float(lines[-1].split('ready in ')[1].split(' s')[0]) >= 0.0


def test_make_setup_warms_after_the_editable_install():
    lines = (ROOT / 'Makefile').read_text().splitlines()
    start = next(i for i, s in enumerate(lines) if s.startswith('$(VENV)/.installed:'))
    recipe = []
    for s in lines[start + 1:]:
        if not s.startswith('\t'):
            break
        recipe.append(s.strip())
    install = next(i for i, s in enumerate(recipe) if 'pip install' in s and ' -e .' in s)
    warm = next(i for i, s in enumerate(recipe) if s == '$(PY) -m spindle_sim.warmup')
    assert install < warm < len(recipe) - 1 and recipe[-1] == 'touch $@'
