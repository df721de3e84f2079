"""Resumable results of a fit-design run: a folder of finished batches, each written atomically.

Layout of the results folder::

    manifest.json          model + settings fingerprint (what every number depends on)
    points/<id>.csv        one finished batch: its rows, full float precision
    fit_design.csv         the whole grid's table (written at the end)

A batch is written to a temporary file in ``points/``, flushed and fsync'ed, then renamed into
place (``os.replace`` is atomic on POSIX), so a run killed at any moment leaves whole batches
or none; leftover ``*.tmp`` files are ignored and removed. On start the finished points are read
back and only the others computed. A folder holding a different fingerprint (other model data
or run settings) is refused, since its numbers would not be comparable; points are keyed by
(speed, clearance, interference), so the grid itself may change between runs (a finer grid
reuses the points it shares with a coarser one).
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
import shutil
from dataclasses import asdict
from pathlib import Path

from .grid import point_key
from .runner import COLUMNS

FORMAT = 2         # 2: the zero_peak_x_um / zero_peak_y_um columns
_INT = ('period', 'unsure', 'status', 'tail_revs')
_STR = ('motion',)


def fingerprint(model, settings) -> dict:
    """What the numbers depend on: model data, run settings, table format."""
    from ... import __version__
    return {'format': FORMAT, 'spindle_sim': __version__, 'model': _jsonable(asdict(model)),
            'settings': settings.as_dict()}


def _jsonable(v):
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, float):
        return repr(v)                     # exact, and no NaN in JSON
    return v


def digest_of(fp: dict) -> str:
    return hashlib.sha256(json.dumps(fp, sort_keys=True).encode()).hexdigest()


class ResultStore:
    """Finished points of one model + settings, in ``directory`` (created if missing)."""

    def __init__(self, directory, fp: dict, fresh: bool = False, flag: str = '--output'):
        self.dir = Path(directory)
        self.points_dir = self.dir / 'points'
        self.fingerprint = fp
        self.digest = digest_of(fp)
        manifest = self.dir / 'manifest.json'
        if fresh and self.points_dir.exists():
            shutil.rmtree(self.points_dir)
        if manifest.exists() and not fresh:
            try:
                old = json.loads(manifest.read_text(encoding='utf-8'))
            except (OSError, ValueError) as e:
                raise ValueError(f'{flag} {self.dir}: unreadable manifest.json ({e}); use '
                                 'another folder or --fresh') from None
            if old.get('digest') != self.digest:
                what = _differences(old.get('fingerprint', {}), fp)
                raise ValueError(f'{flag} {self.dir}: holds results of a different model or '
                                 f'settings ({what}); use another folder, the same settings, '
                                 'or --fresh to discard them')
        self.points_dir.mkdir(parents=True, exist_ok=True)
        if fresh or not manifest.exists():
            _atomic_write(manifest, json.dumps({'digest': self.digest, 'fingerprint': fp},
                                               indent=1, sort_keys=True))
        for tmp in self.points_dir.glob('*.tmp'):
            tmp.unlink(missing_ok=True)

    def load(self) -> dict:
        """{point key: row} of every finished batch."""
        rows = {}
        for f in sorted(self.points_dir.glob('*.csv')):
            for r in read_rows(f.read_text(encoding='utf-8')):
                rows[point_key((r['speed_rpm'], r['clearance_um'], r['interference_um']))] = r
        return rows

    def write_batch(self, rows) -> Path:
        """Write one finished batch atomically; returns its file."""
        from .runner import batch_id
        name = batch_id([(r['speed_rpm'], r['clearance_um'], r['interference_um'])
                         for r in rows])
        path = self.points_dir / f'{name}.csv'
        _atomic_write(path, rows_to_csv(rows))
        return path

    def table(self, grid) -> list:
        """The rows of every grid point, in grid order; ValueError if some are missing."""
        done = self.load()
        missing = [p for p in grid.points() if point_key(p) not in done]
        if missing:
            raise ValueError(f'{len(missing)} of {grid.size} grid points are not computed yet '
                             f'(first: {missing[0]})')
        return [done[point_key(p)] for p in grid.points()]


def _differences(old: dict, new: dict) -> str:
    diff = []
    for section in ('format', 'spindle_sim', 'settings', 'model'):
        a, b = old.get(section), new.get(section)
        if isinstance(a, dict) and isinstance(b, dict):
            diff += [f'{section}.{k}' for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)]
        elif a != b:
            diff.append(section)
    return ', '.join(diff[:6]) or 'unknown'


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + f'.{os.getpid()}.tmp')
    with open(tmp, 'w', encoding='utf-8', newline='') as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    try:
        fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
    except OSError:                      # pragma: no cover - directories not fsync-able
        pass


def _fmt(v) -> str:
    if v is None:
        return ''
    if isinstance(v, bool):
        return '1' if v else '0'
    if isinstance(v, float):
        return 'nan' if math.isnan(v) else repr(v)
    return str(v)


def rows_to_csv(rows) -> str:
    """CSV text of rows (COLUMNS), floats with repr precision (they read back identical)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator='\n')
    w.writerow(COLUMNS)
    for r in rows:
        w.writerow([_fmt(r[c]) for c in COLUMNS])
    return buf.getvalue()


def read_rows(text: str) -> list:
    """Rows back from :func:`rows_to_csv` text, with their types."""
    out = []
    reader = csv.DictReader(io.StringIO(text))
    missing = [c for c in COLUMNS if c not in (reader.fieldnames or ())]
    if missing:
        raise ValueError(f'a results table without the columns {", ".join(missing)} (written '
                         'by an older version): use another folder or --fresh')
    for r in reader:
        row = {}
        for c in COLUMNS:
            v = r[c]
            if c in _STR:
                row[c] = v
            elif c in _INT:
                row[c] = None if v == '' else int(v)
            else:
                row[c] = float(v)
        row['unsure'] = bool(row['unsure'])
        out.append(row)
    return out


def write_table(path, rows) -> str:
    """The whole table as CSV (atomically); returns the path."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    _atomic_write(p, rows_to_csv(rows))
    return str(p)


__all__ = ['ResultStore', 'fingerprint', 'rows_to_csv', 'read_rows', 'write_table']
