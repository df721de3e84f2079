"""Import measured vibrometer data: CSV exports of data recorders, and MCAP recordings.

``import_csv`` reads the text a data recorder such as the HIOKI MR8847 Memory HiCorder writes:
any number of header lines (file name, title, trigger time, range, scaling ...), then a header
row (``"Time","CH1[V]","CH2[V]"``), maybe a row of units, then numeric rows, possibly with a
trailing delimiter. Units come from the header (``name[unit]`` or ``name (unit)`` or a units
row) or from the arguments: displacement in m, mm, µm (``um``), nm, or volts (V, mV) with
``scale_um_per_v``; time in s, ms, µs, ns.

``import_mcap`` reads a measured signal from an MCAP file: a ``Vector3Stamped`` or
``PointStamped`` topic (one sample per message, x and y), a ``Float64MultiArray`` topic (blocks of
samples, one or two channels) or the simulator's own ``PointCloud2`` blocks (fields x, y, t).

The numeric body is parsed by ``np.loadtxt``, from the file itself after the header lines;
what this module adds is the rest: detecting the delimiter (comma, semicolon, tab; decimal comma
with ``;``/tab), header row and units unless given (from the first and last lines), catching
blank and ragged rows (numpy skips the one and, with ``usecols``, accepts the other) by counting
line ends and delimiters, and naming the line of the first ragged, non-numeric or non-finite
row, blank lines counted (numpy gives a row of the body, not a line; a value only numpy refuses
is named by the body's first line).

Both return a :class:`MeasuredSeries` in SI units. Malformed input raises ``ValueError`` naming
the file and the line (or message); where the readable part is meaningful (a last line cut off
by an interrupted export, ``on_error='truncate'``, a cut-off MCAP) it is used and a warning says
so (in ``notes`` and as a :class:`MeasuredDataWarning`).
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import warnings
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

__all__ = ['MeasuredDataWarning', 'MeasuredSeries', 'import_csv', 'import_mcap',
           'length_factor']

# keys as _norm_unit leaves them (lower case, µ/μ as u)
_LENGTH = {'m': 1.0, 'mm': 1e-3, 'um': 1e-6, 'micron': 1e-6, 'microns': 1e-6,
           'micrometer': 1e-6, 'micrometre': 1e-6, 'nm': 1e-9}
_VOLT = {'v': 1.0, 'mv': 1e-3}
_TIME = {'s': 1.0, 'sec': 1.0, 'ms': 1e-3, 'us': 1e-6, 'ns': 1e-9}
_TIME_NAMES = re.compile(r'^(time|t|zeit|sec|seconds|timestamp|time_s)$', re.IGNORECASE)
_UNIT_IN_NAME = re.compile(r'^(.*?)\s*[\[(]\s*([^\])]*)\s*[\])]\s*$')
_DELIMS = (',', ';', '\t')
_UNIFORM_TOL = 1e-3
_HEAD = 1 << 18  # characters looked at for the header (all only if it is longer)


class MeasuredDataWarning(UserWarning):
    """Part of the measured data was not used, or it is unusual (uneven sampling)."""


@dataclass(frozen=True, eq=False)
class MeasuredSeries:
    """A measured displacement signal in SI units."""

    time: np.ndarray  # s, strictly increasing
    x: np.ndarray  # m
    y: np.ndarray | None  # m, or None for one channel
    sample_rate: float  # Hz, from the median sampling interval
    source: str
    notes: tuple[str, ...] = ()

    @property
    def n(self) -> int:
        return int(self.time.size)

    @property
    def duration(self) -> float:
        return float(self.time[-1] - self.time[0]) if self.time.size else 0.0


def _norm_unit(u: str) -> str:
    return u.strip().replace('\u00b5', 'u').replace('\u03bc', 'u').lower()


def length_factor(unit: str, scale_um_per_v: float | None = None, *, where: str = '') -> float:
    """Metres per unit of ``unit`` (µm/mm/m/nm, or V/mV times ``scale_um_per_v``)."""
    u = _norm_unit(unit)
    if u in _LENGTH:
        return _LENGTH[u]
    if u in _VOLT:
        if scale_um_per_v is None:
            raise ValueError(f'{where}displacement in {unit!r} needs scale_um_per_v (the '
                             'vibrometer scale factor in um/V)')
        if not np.isfinite(scale_um_per_v) or scale_um_per_v == 0:
            raise ValueError(f'{where}scale_um_per_v must be a finite non-zero number')
        return _VOLT[u] * float(scale_um_per_v) * 1e-6
    raise ValueError(f'{where}unknown displacement unit {unit!r} (use m, mm, um, nm, V or mV)')


def _split(line: str, delim: str, trim: bool = False) -> list[str]:
    """The fields of ``line``, unquoted; ``trim``: without the empty trailing ones."""
    f = line.split() if delim == ' ' else [
        x.strip().strip('"').strip("'").strip() for x in line.split(delim)]
    while trim and f and not f[-1]:
        f.pop()
    return f


def _number(s: str, decimal: str = '.') -> float | None:
    try:
        return float(s.replace(',', '.') if decimal == ',' else s)
    except ValueError:
        return None


def _numeric_row(line: str, delim: str, decimal: str) -> bool:
    f = _split(line, delim, True)
    return len(f) >= 2 and all(_number(x, decimal) is not None for x in f)


def _count(raw: bytes, value: int) -> int:
    """How many bytes of ``raw`` are ``value``; in pieces (no temporary as large as the file)."""
    octets = np.frombuffer(raw, np.uint8)
    return sum(int(np.count_nonzero(octets[i:i + (1 << 20)] == value))
               for i in range(0, octets.size, 1 << 20))


def _detect(head: list[str], tail: list[str], delimiter: str | None, decimal: str | None,
            where: str) -> tuple[str, str]:
    """Delimiter and decimal mark: those that make the most numeric rows of a sample of the
    first and the last lines."""
    sample = [ln for ln in head if ln.strip()][:60] + [ln for ln in tail if ln.strip()][-40:]
    pairs = [(d, dec) for d in ([delimiter] if delimiter else _DELIMS)
             for dec in ([decimal] if decimal else (['.', ','] if d != ',' else ['.']))]
    hits = [sum(_numeric_row(ln, d, dec) for ln in sample) for d, dec in pairs]
    if not max(hits):
        raise ValueError(f'{where}no numeric data rows found (is this a CSV export of samples?)')
    return pairs[hits.index(max(hits))]  # (the first of the best)


def _name_and_unit(field: str) -> tuple[str, str | None]:
    m = _UNIT_IN_NAME.match(field)
    if m and m.group(2).strip():
        return m.group(1).strip(), m.group(2).strip()
    return field.strip(), None


def _is_unit(s: str) -> bool:
    u = _norm_unit(s.strip('[]() '))
    return u in _LENGTH or u in _VOLT or u in _TIME


def _pick(spec: Any, names: list[str], where: str, what: str) -> int:
    if isinstance(spec, (int, np.integer)) and not isinstance(spec, bool):
        if not 0 <= int(spec) < len(names):
            raise ValueError(f'{where}{what} column index {spec} out of range '
                             f'(0..{len(names) - 1})')
        return int(spec)
    want = str(spec).strip().lower()
    for i, n in enumerate(names):
        if n.lower() == want:
            return i
    raise ValueError(f'{where}no {what} column {spec!r} (columns: {", ".join(names)})')


def import_csv(path: str | os.PathLike, *, time_column: Any = None, x_column: Any = None,
               y_column: Any = None, unit: str | Sequence[str] | None = None,
               time_unit: str | None = None,
               scale_um_per_v: float | Sequence[float] | None = None,
               delimiter: str | None = None, decimal: str | None = None,
               header_row: int | None = None, on_error: str = 'raise') -> MeasuredSeries:
    """Read a recorder's CSV export of one or two displacement channels (see the module doc).

    Columns are names (as in the header, without the unit) or 0-based indexes; by default the
    time column is the one named ``Time`` (or the first), x and y the next one or two columns
    with a length or voltage unit. ``unit`` (one for both, or ``(x_unit, y_unit)``) overrides
    the header's units; ``scale_um_per_v`` converts volts (one, or one per channel).
    ``header_row`` is the 1-based line number of the column-name row. ``on_error='truncate'``
    keeps the rows before the first bad one instead of raising.
    """
    path = os.fspath(path)
    if on_error not in ('raise', 'truncate'):
        raise ValueError("on_error must be 'raise' or 'truncate'")
    if delimiter is not None and delimiter not in (',', ';', '\t', ' '):
        raise ValueError(f'delimiter {delimiter!r} is not one of "," ";" "\\t" " "')
    try:
        with open(path, 'rb') as fh:
            raw = fh.read()
    except OSError as exc:
        raise OSError(exc.errno, f'cannot read the measured data: {exc.strerror}', path) from exc
    for enc in ('utf-8-sig', 'cp932', 'latin-1'):
        with contextlib.suppress(UnicodeDecodeError):
            text = raw.decode(enc)
            break
    if '\n' not in text:
        text = text.replace('\r', '\n')  # the line ends of old Macs
        raw = text.encode()  # (counted below: line ends and delimiters, ASCII in every encoding)
    nlines = _count(raw, 10) + (not text.endswith('\n'))
    head_cut = len(text) > _HEAD  # the first lines, the header among them, end in a cut line
    lines = text[:_HEAD].split('\n')[:-1] if head_cut else text.split('\n')
    notes: list[str] = []
    warns: list[str] = []
    if enc != 'utf-8-sig':
        notes.append(f'text decoded as {enc}')
    tail = lines[-300:] if not head_cut else text[-(1 << 16):].split('\n')[1:][-300:]
    delim, dec = _detect(lines[:300], tail, delimiter, decimal, f'{path}: ')
    if header_row is not None and not 1 <= header_row <= nlines:
        raise ValueError(f'{path}: header_row {header_row} is outside the file (1..{nlines})')
    after = header_row or 0  # the first line that may be a row
    if head_cut and not any(_numeric_row(ln, delim, dec) for ln in lines[after:]):
        lines = text.split('\n')  # a header longer than the lines read first
    first_data = next((k for k in range(after, len(lines))
                       if _numeric_row(lines[k], delim, dec)), None)
    if first_data is None:
        raise ValueError(f'{path}:{header_row}: no numeric rows after the header row')
    ncols = len(_split(lines[first_data], delim, True))
    above = [i for i in range(first_data) if lines[i].strip()]  # the header's non-blank lines
    hdr_idx = header_row - 1 if header_row is not None else (above[-1] if above else None)
    fields = [] if hdr_idx is None else _split(lines[hdr_idx], delim, True)
    units_row: list[str] = []
    # A row of bare units between the names and the data ("s;um;um")?
    if (header_row is None and len(above) > 1 and any(fields)
            and all(_is_unit(f) or f == '' for f in fields)):
        units_row = [f.strip('[]() ') for f in fields]
        hdr_idx = above[-2]
        fields = _split(lines[hdr_idx], delim, True)
    names: list[str] = []
    hdr_units: list[str | None] = []
    for i, f in enumerate(fields):
        name, u = _name_and_unit(f)
        names.append(name or f'column{i}')
        hdr_units.append(units_row[i] if i < len(units_row) and units_row[i] else u)
    notes.append('no header row: columns taken by position' if hdr_idx is None
                 else f'header row at line {hdr_idx + 1}')
    names = (names + [f'column{i}' for i in range(len(names), ncols)])[:ncols]
    hdr_units = (hdr_units + [None] * ncols)[:ncols]
    where_hdr = f'{path}:{(first_data if hdr_idx is None else hdr_idx) + 1}: '

    # -- columns
    if time_column is not None:
        ti = _pick(time_column, names, where_hdr, 'time')
    else:
        ti = next((i for i, n in enumerate(names) if _TIME_NAMES.match(n)), 0)
        if not _TIME_NAMES.match(names[ti]):
            notes.append(f'time taken from column {ti} ({names[ti]})')
    if x_column is not None:
        cols = [_pick(x_column, names, where_hdr, 'x')]
        if y_column is not None:
            cols.append(_pick(y_column, names, where_hdr, 'y'))
    elif y_column is not None:
        raise ValueError(f'{where_hdr}y_column given without x_column')
    else:
        cands = []  # the columns of a length or voltage unit (no unit: if given or no header)
        for i, u in enumerate(hdr_units):
            if i == ti:
                continue
            if (unit is not None or hdr_idx is None) if u is None else (
                    _norm_unit(u) in _LENGTH or _norm_unit(u) in _VOLT):
                cands.append(i)
            elif u is not None and not _is_unit(u):
                warns.append(f'column {names[i]!r} has unit {u!r}, not a known displacement '
                             'unit: not used')
        if not cands:
            raise ValueError(f'{where_hdr}no displacement column (columns: {", ".join(names)}'
                             '); give x_column= and unit=')
        cols = cands[:2]
        if len(cands) > 2:
            notes.append('used the first two displacement columns, ignored: '
                         + ', '.join(names[i] for i in cands[2:]))
    if ti in cols or len(set(cols)) != len(cols):
        raise ValueError(f'{where_hdr}time, x and y must be different columns')

    # -- units
    units = [unit] * len(cols) if isinstance(unit, str) or unit is None else list(unit)
    if len(units) < len(cols):
        raise ValueError(f'{path}: give one unit, or one per displacement column')
    scales = (list(scale_um_per_v) if isinstance(scale_um_per_v, (list, tuple, np.ndarray))
              else [scale_um_per_v] * len(cols))
    if len(scales) < len(cols):
        raise ValueError(f'{path}: give one scale_um_per_v, or one per displacement column')
    factors = []
    for k, c in enumerate(cols):
        u = units[k] if units[k] is not None else hdr_units[c]
        if u is None:
            raise ValueError(f'{where_hdr}column {names[c]!r} has no unit; give unit= '
                             '(m, mm, um, nm, or V with scale_um_per_v)')
        factors.append(length_factor(u, scales[k], where=f'{where_hdr}column {names[c]!r}: '))
        notes.append(f'{"xy"[k]} from {names[c]} [{u}]' + (
            f' at {scales[k]:g} um/V' if _norm_unit(u) in _VOLT else ''))
    tu = time_unit or hdr_units[ti] or 's'
    tfac = _TIME.get(_norm_unit(tu))
    if tfac is None:
        raise ValueError(f'{where_hdr}unknown time unit {tu!r} (use s, ms, us or ns)')
    notes.append(f'time from {names[ti]} [{tu}]')
    if delim != ',':
        notes.append('delimiter ' + {';': 'semicolon', '\t': 'tab', ' ': 'space'}[delim]
                     + (', decimal comma' if dec == ',' else ''))

    # -- rows: numpy parses the body, from the file itself if it has a decimal point; a body
    # it does not take whole is looked at line by line for the first bad one
    want, nrows = [ti] + cols, nlines - first_data
    even = delim != ' ' and (  # as many delimiters on every line of the body as on the first
        _count(raw, ord(delim)) - sum(ln.count(delim) for ln in lines[:first_data])
        == lines[first_data].count(delim) * nrows)

    def parse(rows: Any, **kw: Any) -> np.ndarray:
        return np.loadtxt(rows, delimiter=None if delim == ' ' else delim, usecols=want,
                          comments=None, quotechar='"', dtype=np.float64, ndmin=2, **kw)
    arr = None
    row_line: Sequence[int] = range(first_data, nlines)  # the line index of each row
    if even:  # (with a decimal comma the delimiter is ';' or a tab)
        with contextlib.suppress(ValueError):
            arr = (parse(path, skiprows=first_data, encoding=enc) if dec == '.'
                   else parse(text.replace(',', '.').split('\n')[first_data:]))
    if arr is None or len(arr) != nrows or not np.isfinite(arr).all():
        lines = text.split('\n')
        row_line = [i for i in range(first_data, len(lines)) if lines[i].strip()]
        body = [lines[i] for i in row_line]
        rows = [ln.replace(',', '.') for ln in body] if dec == ',' else body

        def first_bad() -> tuple[int, str | None]:
            for k, ln in enumerate(rows):
                f = _split(ln, delim)
                if len(f) != ncols and len(_split(ln, delim, True)) != ncols:
                    return k, f'ragged row: {len(f)} fields, the data has {ncols}'
                for j in want:
                    v = _number(f[j])
                    if v is None or not math.isfinite(v):
                        return k, (f'column {names[j]!r}: {_split(body[k], delim)[j]!r} is not '
                                   + ('a number' if v is None else 'a finite number'))
            return len(rows), None
        k, why = first_bad()
        try:
            arr = parse(rows[:k]) if k else np.empty((0, len(want)))
        except ValueError as exc:
            raise ValueError(f'{path}:{first_data + 1}: the rows do not parse: {exc}') from None
        if why is not None:
            # A bad last line is what an interrupted export leaves: use the rows before it.
            if on_error == 'truncate' or (0 < k == len(rows) - 1 and 'finite' not in why):
                warns.append(f'line {row_line[k] + 1}: {why}; used the {k} rows before it')
            else:
                raise ValueError(f'{path}:{row_line[k] + 1}: {why}')
    if len(arr) < 2:
        raise ValueError(f'{path}: fewer than 2 usable samples')
    t = arr[:, 0] * tfac
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        j = int(bad[0]) + 1
        msg = f'time is not increasing ({arr[j - 1, 0]:g} then {arr[j, 0]:g} {tu})'
        if on_error != 'truncate' or j < 2:
            raise ValueError(f'{path}:{row_line[j] + 1}: {msg}')
        warns.append(f'line {row_line[j] + 1}: {msg}; used the {j} rows before it')
        arr, t = arr[:j], t[:j]
    y = arr[:, 2] * factors[1] if len(cols) > 1 else None
    return _finish(t, arr[:, 1] * factors[0], y, path, notes, warns)


def _finish(t: np.ndarray, x: np.ndarray, y: np.ndarray | None, source: str,
            notes: list[str], warns: list[str]) -> MeasuredSeries:
    dt = np.diff(t)
    step = float(np.median(dt))
    spread = float(np.max(np.abs(dt - step)) / step)
    if spread > _UNIFORM_TOL:
        warns.append(f'sampling interval varies by up to {100 * spread:.2g} % of its median')
    for w in warns:
        warnings.warn(MeasuredDataWarning(f'{source}: {w}'), stacklevel=3)
    for a in (t, x, y):
        if a is not None:
            a.setflags(write=False)
    return MeasuredSeries(t, x, y, 1.0 / step, source,
                          tuple(notes) + tuple(f'warning: {w}' for w in warns))


_OUR_TOPIC = '/vibrometer/displacement'  # the simulator's own, every sample
_MCAP_TYPES = ('geometry_msgs/msg/Vector3Stamped', 'geometry_msgs/msg/PointStamped',
               'std_msgs/msg/Float64MultiArray', 'sensor_msgs/msg/PointCloud2')


def import_mcap(path: str | os.PathLike, topic: str | None = None, *, unit: str = 'm',
                scale_um_per_v: float | None = None,
                sample_rate: float | None = None) -> MeasuredSeries:
    """Read a measured signal from an MCAP topic (see the module doc); values in ``unit``.

    For ``Float64MultiArray`` blocks each message's log time is the time of its first sample;
    the layout ``[samples, 2]`` (interleaved) or ``[2, samples]`` gives x and y, one dimension
    (or none) gives x only; the sample rate is ``sample_rate`` or follows from the block times.
    """
    from . import cdr
    from .mcap_reader import BagReader, TruncatedMcapWarning

    path = os.fspath(path)
    fac = length_factor(unit, scale_um_per_v, where=f'{path}: ')
    notes: list[str] = []
    warns: list[str] = []
    with warnings.catch_warnings(), BagReader(path) as reader:
        warnings.simplefilter('ignore', TruncatedMcapWarning)  # (ours below says so)
        if topic is None:
            cands = [t for t, ty in reader.topics.items() if ty in _MCAP_TYPES]
            if not reader.status.used_summary and not cands:
                # a scanned file learns its channels while reading: read them all first
                for _ in reader.messages(raw=True):
                    pass
                cands = [t for t, ty in reader.topics.items() if ty in _MCAP_TYPES]
            if _OUR_TOPIC in cands:  # a recording of ours, complete or cut off
                cands = [_OUR_TOPIC]
            if len(cands) != 1:
                raise ValueError(f'{path}: {"several" if cands else "no"} topics of a '
                                 f'measurable type ({", ".join(cands) or "none"}); give topic= '
                                 f'(types read: {", ".join(_MCAP_TYPES)})')
            topic = cands[0]
        ts: list[Any] = []  # the sample times (s) of each message, or else
        blocks: list[tuple[int, int]] = []  # the time (ns) and length of each block
        xs: list[Any] = []
        ys: list[Any] = []
        for k, m in enumerate(reader.messages(topic)):
            mtype, v, t = m.type, m.value, None
            where = f'{path}: {topic} message {k} (log time {m.log_time} ns): '
            if m.type not in _MCAP_TYPES:
                raise ValueError(f'{path}: topic {topic} is {m.type}, not one of '
                                 f'{", ".join(_MCAP_TYPES)}')
            if m.type in _MCAP_TYPES[:2]:
                p = v.vector if m.type.endswith('Vector3Stamped') else v.point
                t, x, y = [(v.header.stamp.to_ns() or m.log_time) * 1e-9], [p.x], [p.y]
            elif m.type == 'sensor_msgs/msg/PointCloud2':
                f = cdr.cloud_arrays(v)
                if 'x' not in f:
                    raise ValueError(f'{where}PointCloud2 without an x field')
                x, y, stamp = f['x'], f.get('y'), v.header.stamp.to_ns()
                if 't' in f:
                    t = stamp * 1e-9 + f['t']
                blocks.append((stamp or m.log_time, x.size))
            else:
                x, y = _array_block(v, where)
                blocks.append((m.log_time, x.size))
            if t is not None:
                ts.append(t)
            xs.append(x)
            ys.append(y)
        st = reader.status
        if st.truncated:
            warns.append(f'incomplete MCAP, read up to byte {st.stopped_at} of {st.file_size} '
                         f'({st.reason})')
    if not xs:
        raise ValueError(f'{path}: topic {topic} has no messages')
    x = np.concatenate(xs)
    y = None if any(a is None for a in ys) else np.concatenate(ys)
    t = np.concatenate(ts) if ts else _block_time(np.asarray(blocks), sample_rate, path)
    if t.size < 2:
        raise ValueError(f'{path}: topic {topic} has fewer than 2 samples')
    for name, a in (('x', x), ('y', y)):
        if a is not None and not np.all(np.isfinite(a)):
            i = int(np.flatnonzero(~np.isfinite(a))[0])
            raise ValueError(f'{path}: topic {topic} sample {i}: {name} is not finite')
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        raise ValueError(f'{path}: topic {topic} sample {int(bad[0]) + 1}: time is not '
                         f'increasing ({t[bad[0]]:.9f} then {t[bad[0] + 1]:.9f} s)')
    notes.append(f'{topic} ({mtype}), unit {unit}')
    return _finish(t, x * fac, None if y is None else y * fac, path, notes, warns)


def _array_block(v: Any, where: str) -> tuple[np.ndarray, np.ndarray | None]:
    data = np.asarray(v.data, dtype=np.float64)[v.layout.data_offset:]
    dims = v.layout.dim
    if len(dims) <= 1:
        return data[:dims[0].size if dims else data.size], None
    if len(dims) == 2:
        a, b = dims[0].size, dims[1].size
        if a * b > data.size:
            raise ValueError(f'{where}layout {a}x{b} needs {a * b} values, has {data.size}')
        blk = data[:a * b].reshape(a, b)
        if b in (1, 2):
            return blk[:, 0], (blk[:, 1] if b == 2 else None)
        if a in (1, 2):
            return blk[0], (blk[1] if a == 2 else None)
    raise ValueError(f'{where}Float64MultiArray layout {[d.size for d in dims]} is not '
                     '[samples], [samples, 1|2] or [1|2, samples]')


def _block_time(blocks: np.ndarray, rate: float | None, path: str) -> np.ndarray:
    times, lens = blocks[:, 0], blocks[:, 1]
    if rate is None:
        if times.size < 2:
            raise ValueError(f'{path}: one block only: give sample_rate=')
        span = np.diff(times) * 1e-9
        rate = float(np.median(lens[:-1] / span)) if np.all(span > 0) else None
        if not rate:
            raise ValueError(f'{path}: block times are not increasing: give sample_rate=')
    return np.concatenate([t * 1e-9 + np.arange(n) / rate for t, n in zip(times, lens)])
