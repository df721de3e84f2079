"""Columns of numbers written as they come: CSV, NPY or NPZ, memory independent of length.

``.csv``: a header line of names, then rows (``%.10g``). ``.npy``: one structured array (a
field per column, ``np.load(f)['x_r_m']``), its header written for the promised row count and
the rows appended. ``.npz``: one array per column (``np.load(f)['x_r_m']``), uncompressed,
each column streamed to a temporary ``.npy`` beside the file and stored into the archive at
:meth:`ColumnWriter.close`. A writer that is not closed properly leaves no file behind.
"""

from __future__ import annotations

import contextlib
import os
import zipfile
from pathlib import Path

import numpy as np

ENDINGS = ('.csv', '.npy', '.npz')


class ColumnWriter:
    """Write ``rows`` rows of the float columns ``names`` to ``path``, piece by piece."""

    def __init__(self, path, names, rows: int):
        self.path = Path(path)
        if self.path.suffix not in ENDINGS:
            raise ValueError(f'data={str(path)!r}: allowed endings {", ".join(ENDINGS)}')
        self.names = tuple(names)
        self.rows = int(rows)
        self._written = 0
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._tmp = self.path.with_name(self.path.name + '.part')
        kind = self.path.suffix
        if kind == '.npz':
            self._cols = [self.path.with_name(f'{self.path.name}.{n}.npy.part') for n in names]
            self._files = [open(p, 'wb') for p in self._cols]
            for f in self._files:
                np.lib.format.write_array_header_1_0(f, {'descr': '<f8', 'fortran_order': False,
                                                         'shape': (self.rows,)})
        else:
            self._file = open(self._tmp, 'wb' if kind == '.npy' else 'w')
            if kind == '.npy':
                dtype = np.dtype([(n, '<f8') for n in names])
                self._dtype = dtype
                np.lib.format.write_array_header_1_0(self._file, {
                    'descr': np.lib.format.dtype_to_descr(dtype), 'fortran_order': False,
                    'shape': (self.rows,)})
            else:
                self._file.write(','.join(names) + '\n')

    def write(self, columns) -> None:
        """The next rows: a sequence of 1-D arrays, one per column, of equal length."""
        cols = [np.asarray(c, dtype='<f8') for c in columns]
        n = cols[0].size
        if self._written + n > self.rows:
            raise ValueError(f'{self.path}: {self._written + n} rows for {self.rows} promised')
        kind = self.path.suffix
        if kind == '.npz':
            for f, c in zip(self._files, cols):
                f.write(c.tobytes())
        elif kind == '.npy':
            rec = np.empty(n, dtype=self._dtype)
            for name, c in zip(self.names, cols):
                rec[name] = c
            self._file.write(rec.tobytes())
        else:
            np.savetxt(self._file, np.column_stack(cols), delimiter=',', fmt='%.10g')
        self._written += n

    def close(self) -> str:
        """Finish the file (all promised rows must have come); its path."""
        if self._written != self.rows:
            self.abort()
            raise ValueError(f'{self.path}: {self._written} rows written of {self.rows}')
        if self.path.suffix == '.npz':
            for f in self._files:
                f.close()
            with zipfile.ZipFile(self._tmp, 'w', zipfile.ZIP_STORED, allowZip64=True) as z:
                for name, p in zip(self.names, self._cols):
                    z.write(p, f'{name}.npy')
                    os.unlink(p)
        else:
            self._file.close()
        os.replace(self._tmp, self.path)
        return str(self.path)

    def abort(self) -> None:
        """Remove what was written."""
        files = self._files if self.path.suffix == '.npz' else [self._file]
        for f in files:
            f.close()
        for p in (self._cols if self.path.suffix == '.npz' else []) + [self._tmp]:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(p)


__all__ = ['ColumnWriter', 'ENDINGS']
