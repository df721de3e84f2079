"""Helpers shared by the command lines (``spindle-sim`` and ``spindle_replay``).

Strict JSON for every ``--json`` output: NaN and +-Infinity become ``null``.
``json.dumps`` writes ``NaN`` / ``Infinity`` by default, which is not JSON (``jq``, JavaScript and
most parsers refuse it). :func:`finite` turns every non-finite float (also numpy scalars and
arrays, inside nested dicts, lists and tuples) into ``None``; :func:`dumps` then serialises with
``allow_nan=False``, so a value that slipped through is an error, not invalid output. Imports
nothing heavy (numpy values are recognised by their ``tolist`` method).

One-line error text: :func:`error_text` names the file of an OSError without Python reprs.
"""

from __future__ import annotations

import json
import math
import sys

__all__ = ['dumps', 'error_text', 'finite', 'print_json', 'version_text']


def finite(value):
    """``value`` with non-finite floats as None and numpy scalars / arrays as Python values."""
    if isinstance(value, dict):
        return {_key(k): finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite(v) for v in value]
    if value is None or isinstance(value, (str, bool, int)):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    tolist = getattr(value, 'tolist', None)          # numpy scalar or array
    if callable(tolist):
        return finite(tolist())
    return value


def _key(k):
    if k is None or isinstance(k, (str, bool, int)):
        return k
    if isinstance(k, float):
        return k if math.isfinite(k) else str(k)
    tolist = getattr(k, 'tolist', None)
    return _key(tolist()) if callable(tolist) else k


def dumps(value, indent: int | None = 1, **kw) -> str:
    """Strict JSON text of ``value`` (non-finite numbers as null)."""
    return json.dumps(finite(value), indent=indent, allow_nan=False, **kw)


def print_json(value, indent: int | None = 1, file=None, **kw) -> None:
    """Print :func:`dumps` of ``value`` on ``file`` (default stdout)."""
    print(dumps(value, indent=indent, **kw), file=sys.stdout if file is None else file)


def error_text(exc: BaseException) -> str:
    """``exc`` as one line: 'PATH: reason' for an OSError with a file name, else str(exc)."""
    if isinstance(exc, OSError) and exc.filename is not None and exc.strerror:
        text = f'{exc.filename}: {exc.strerror}'
        return text + (f' ({exc.filename2})' if exc.filename2 is not None else '')
    return str(exc) or type(exc).__name__


def version_text(prog: str) -> str:
    """'PROG 0.1.0' for argparse's ``action='version'``."""
    from .. import __version__
    return f'{prog} {__version__}'
