"""The folded kernels against the copies they replaced (:mod:`kernel_equivalence_cases`), bit
for bit, both compiled in one fresh process.

The cases run in a child pytest with its own, empty numba cache: a kernel loaded from the cache
was compiled in another process (the warmup's) and can differ from a fresh compile of the same
arithmetic in the last bit (fastmath lets LLVM contract and reorder per compile), which would
make the old-vs-new comparison fail for a reason that is not the code's. Compiled side by side,
old and new must agree exactly.
"""

import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def test_folded_kernels_equal_the_copies_they_replaced(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / 'numba'))
    r = subprocess.run([sys.executable, '-m', 'pytest', '-q', '-p', 'no:cacheprovider',
                        '--rootdir', str(HERE.parent), str(HERE / 'kernel_equivalence_cases.py')],
                       cwd=HERE.parent, env=env, capture_output=True, text=True, timeout=1500)
    assert r.returncode == 0, r.stdout[-4000:] + r.stderr[-2000:]
    assert ' passed' in r.stdout and 'failed' not in r.stdout, r.stdout[-2000:]
