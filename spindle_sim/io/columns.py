"""Columns of numbers written as they come: CSV, NPY or NPZ, memory independent of length.

``.csv``: a header line of names, then rows (``%.10g``). ``.npy``: one structured array (a
field per column, ``np.load(f)['x_r_m']``), its header written for the promised row count and
the rows appended. ``.npz``: one array per column (``np.load(f)['x_r_m']``), uncompressed,
each column streamed to a temporary ``.npy`` beside the file and stored into the archive at
:meth:`ColumnWriter.close`. A writer that is not closed properly leaves no file behind.
"""

from __future__ import annotations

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
        # what is written now: a .npy for each column (.npz), else the file itself
        self._parts = ([self.path.with_name(f'{self.path.name}.{n}.npy.part') for n in names]
                       if kind == '.npz' else [self._tmp])
        self._files = [open(p, 'w' if kind == '.csv' else 'wb') for p in self._parts]
        if kind == '.csv':
            self._files[0].write(','.join(names) + '\n')
        else:  # a row of the .npy: a structured record of the columns, or a column's value
            dtypes = [np.dtype('<f8')] * len(names) if kind == '.npz' else [
                np.dtype([(n, '<f8') for n in names])]
            for f, dtype in zip(self._files, dtypes):
                np.lib.format.write_array_header_1_0(f, {
                    'descr': np.lib.format.dtype_to_descr(dtype), 'fortran_order': False,
                    'shape': (self.rows,)})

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
        elif kind == '.npy':  # (records of float64 fields: the bytes of the rows)
            self._files[0].write(np.column_stack(cols).tobytes())
        else:
            np.savetxt(self._files[0], np.column_stack(cols), delimiter=',', fmt='%.10g')
        self._written += n

    def close(self) -> str:
        """Finish the file (all promised rows must have come); its path."""
        if self._written != self.rows:
            self.abort()
            raise ValueError(f'{self.path}: {self._written} rows written of {self.rows}')
        for f in self._files:
            f.close()
        if self.path.suffix == '.npz':
            with zipfile.ZipFile(self._tmp, 'w', zipfile.ZIP_STORED, allowZip64=True) as z:
                for name, p in zip(self.names, self._parts):
                    z.write(p, f'{name}.npy')
                    os.unlink(p)
        os.replace(self._tmp, self.path)
        return str(self.path)

    def abort(self) -> None:
        """Remove what was written."""
        for f in self._files:
            f.close()
        for p in {*self._parts, self._tmp}:
            p.unlink(missing_ok=True)


__all__ = ['ColumnWriter', 'ENDINGS']
