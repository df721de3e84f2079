"""The checkers of the package's layout rules (issue 21), used by test_layout.py and
test_core_imports.py. Each takes its input (folders, names, files) as arguments, so a test can
run it on a planted violation as well as on the package.

- :func:`walk`: every module and subpackage below a folder, by pkgutil, without importing.
- :func:`ast_imports` / :func:`banned_in_source`: what a file imports anywhere (also inside
  functions), relative imports resolved.
- :func:`loaded_by`: what importing modules loads at run time (a subprocess), and which of our
  own modules imported a banned top-level package.
- :func:`loose_root_modules`: modules at a package's root beyond the allowed ones.
- :func:`suffix_pairs`: two names one of which is the other plus ``_xxx`` or an inflection.
"""

from __future__ import annotations

import ast
import json
import pkgutil
import subprocess
import sys
from pathlib import Path

import spindle_sim

PACKAGE_DIR = Path(spindle_sim.__file__).resolve().parent
ROOT_ALLOWED = ('__init__', 'interface', 'warmup')
EDGE_NAMES = ('cli', 'plots')           # the only feature modules allowed argparse, matplotlib
INFLECTIONS = ('d', 'ed', 's', 'es', 'ion', 'ions', 'ment', 'ments', 'ing', 'r', 'er')


def walk(package: str = 'spindle_sim', folder: Path | None = None) -> list:
    """Dotted names of every module and subpackage below ``package`` (its folder ``folder``,
    default: found from spindle_sim's), ``package`` itself first; nothing is imported."""
    if folder is None:
        folder = PACKAGE_DIR.joinpath(*package.split('.')[1:])
    out = [package]
    for m in pkgutil.iter_modules([str(folder)]):
        name = f'{package}.{m.name}'
        if m.ispkg:
            out += walk(name, Path(folder) / m.name)
        else:
            out.append(name)
    return out


def source_of(module: str, package_dir: Path = PACKAGE_DIR) -> Path:
    """The file of dotted ``module`` (a package's __init__.py)."""
    parts = module.split('.')[1:]
    base = package_dir.joinpath(*parts)
    return base / '__init__.py' if base.is_dir() else base.with_suffix('.py')


def ast_imports(path: Path, module: str) -> set:
    """Absolute dotted names ``path`` (the source of ``module``) imports anywhere in the file,
    relative imports resolved; ``from a import b`` gives both ``a`` and ``a.b``."""
    tree = ast.parse(Path(path).read_text(encoding='utf-8'))
    is_pkg = Path(path).name == '__init__.py'
    here = module.split('.') if is_pkg else module.split('.')[:-1]
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[:len(here) - (node.level - 1)]
                target = '.'.join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            out.add(target)
            out.update(f'{target}.{a.name}' for a in node.names if a.name != '*')
    return out


def banned_in_source(path: Path, module: str, banned_top=(), banned_modules=()) -> list:
    """Sorted imports of ``path`` whose top-level package is in ``banned_top`` (e.g.
    matplotlib) or that are, or are below, one of ``banned_modules`` (dotted names, e.g. a
    ``plots`` module of ours)."""
    bad = set()
    for name in ast_imports(path, module):
        if name.split('.')[0] in banned_top:
            bad.add(name)
        for b in banned_modules:
            if name == b or name.startswith(b + '.'):
                bad.add(name)
    return sorted(bad)


_PROBE = r"""
import builtins, importlib, json, sys
modules, banned, ours = json.loads(sys.argv[1])
importers = []
_import = builtins.__import__

def hook(name, globals=None, locals=None, fromlist=(), level=0):
    who = (globals or {}).get('__name__') or ''
    if level == 0 and name.split('.')[0] in banned and who.split('.')[0] in ours:
        importers.append([who, name])
    return _import(name, globals, locals, fromlist, level)

builtins.__import__ = hook
first = {}
for m in modules:
    importlib.import_module(m)
    for b in banned:
        if b in sys.modules and b not in first:
            first[b] = m
print(json.dumps({'importers': sorted(set(map(tuple, importers))), 'loaded_after': first}))
"""


def loaded_by(modules, banned, ours=('spindle_sim',), path=None) -> dict:
    """Import ``modules`` in turn in a fresh interpreter (``path`` prepended to sys.path).
    {'importers': [(our module, banned module it imported)], 'loaded_after': {banned package:
    the first of ``modules`` after whose import it was in sys.modules}}. ``importers`` sees
    imports made through another of our modules too (a compute module importing one that
    imports matplotlib); third-party packages that load a banned one (scipy loads argparse
    through numpy.testing) are not ours, so only ``loaded_after`` sees them."""
    env = None
    if path is not None:
        import os
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(
            [str(path)] + [p for p in [os.environ.get('PYTHONPATH')] if p]))
    out = subprocess.run([sys.executable, '-c', _PROBE,
                          json.dumps([list(modules), list(banned), list(ours)])],
                         capture_output=True, text=True, env=env)
    if out.returncode:
        raise AssertionError(f'importing {modules} failed:\n{out.stderr}')
    r = json.loads(out.stdout)
    r['importers'] = [tuple(x) for x in r['importers']]
    return r


def loose_root_modules(folder: Path = PACKAGE_DIR, allowed=ROOT_ALLOWED) -> list:
    """Modules (not subpackages) at the root of the package in ``folder`` beyond ``allowed``."""
    return sorted(m.name for m in pkgutil.iter_modules([str(folder)])
                  if not m.ispkg and m.name not in allowed)


def _stems(name: str) -> set:
    return {name, name[:-1]} if name.endswith('e') else {name}


def suffix_pairs(names) -> list:
    """Sorted pairs (a, b) of distinct names in ``names`` where b is a plus ``_xxx``
    (replay / replay_source) or a plus an inflection, after dropping a final e (calibrate /
    calibration, measure / measured, figure / figures)."""
    names = sorted({n for n in names if not n.startswith('__')})
    pairs = set()
    for a in names:
        for b in names:
            if a == b:
                continue
            if b.startswith(a + '_') or any(b == s + i for s in _stems(a) for i in INFLECTIONS):
                pairs.add((a, b))
    return sorted(pairs)


def compute_modules(package: str = 'spindle_sim.features', folder: Path | None = None) -> list:
    """The modules under ``package`` not named cli or plots (packages' __init__ included)."""
    return [m for m in walk(package, folder) if m.rsplit('.', 1)[-1] not in EDGE_NAMES]


def edge_modules(package: str = 'spindle_sim.features', folder: Path | None = None) -> list:
    """The modules under ``package`` named cli or plots (their importers are banned too)."""
    return [m for m in walk(package, folder) if m.rsplit('.', 1)[-1] in EDGE_NAMES]
