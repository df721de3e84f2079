"""The fit-design grid: speeds x outer-ring clearances x inner-ring interferences (edge units).

A grid is three strictly increasing tuples of values in rpm and um. :func:`from_ranges` builds it
from ``(start, stop, step)`` triples as the command line takes them (stop included), and every
value is checked against :data:`spindle_sim.core.params.INPUT_RANGES`; a bad grid raises
ValueError naming the flag (``--clearance-um``) and the reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ...core.params import INPUT_RANGES, RPM, UM, check_range

# The grid. Speed step 500 rpm: the first amplitude peak (2X on the pendulum mode of the
# rings in their bores, ~7,100 rpm at C0 4 um, moving as 1/sqrt(C0)) and the narrowest motion
# bands of the route to chaos (~1,000 rpm wide, MODEL.md) get >= 2-3 points each and the jumps
# of amplitude between motion regimes are placed to +-250 rpm; the default grid then runs in
# about 3 minutes on 2 cores (bench/bench_design.py). 1000 rpm would halve that but put one
# point in a period-doubling band; 250 rpm doubles it.
DEFAULT_SPEED_RPM = (1000.0, 20000.0, 500.0)
DEFAULT_CLEARANCE_UM = (0.0, 12.0, 1.0)
DEFAULT_INTERFERENCE_UM = (2.0, 22.0, 2.0)

# axis name -> (command-line flag, INPUT_RANGES key)
AXES = {'speed_rpm': '--speed-rpm', 'clearance_um': '--clearance-um',
        'interference_um': '--interference-um'}
MAX_POINTS = 1_000_000
DECIMALS = 9          # grid values are rounded to this many decimals (no 0.1-step drift)


def frange(start: float, stop: float, step: float, flag: str = 'range') -> tuple:
    """start, start + step, ... up to and including ``stop`` (within 1e-9 of a step)."""
    vals = []
    for name, v in (('start', start), ('stop', stop), ('step', step)):
        try:
            v = float(v)
        except (TypeError, ValueError):
            raise ValueError(f'{flag}: {name}={v!r} is not a number') from None
        if not math.isfinite(v):
            raise ValueError(f'{flag}: {name}={v!r} is not finite')
        vals.append(v)
    start, stop, step = vals
    if stop < start:
        raise ValueError(f'{flag} {start:g} {stop:g} {step:g}: reversed range (start > stop); '
                         f'give START STOP STEP with START <= STOP')
    if not step > 0:
        raise ValueError(f'{flag} {start:g} {stop:g} {step:g}: step must be > 0')
    n = int(math.floor((stop - start) / step + 1e-9)) + 1
    if n > MAX_POINTS:
        raise ValueError(f'{flag} {start:g} {stop:g} {step:g}: {n} values, more than '
                         f'{MAX_POINTS}')
    return tuple(round(start + k * step, DECIMALS) for k in range(n))


@dataclass(frozen=True)
class Grid:
    """Speeds (rpm), clearances C0 (um) and interferences (um), each strictly increasing."""

    speeds_rpm: tuple
    clearances_um: tuple
    interferences_um: tuple

    def __post_init__(self):
        for axis, flag in AXES.items():
            object.__setattr__(self, _field(axis),
                               _check_axis(axis, flag, getattr(self, _field(axis))))
        if self.size > MAX_POINTS:
            raise ValueError(f'grid of {self.size} points is larger than {MAX_POINTS}')

    @property
    def shape(self) -> tuple:
        return len(self.speeds_rpm), len(self.clearances_um), len(self.interferences_um)

    @property
    def size(self) -> int:
        s, c, i = self.shape
        return s * c * i

    def points(self) -> list:
        """Every (speed_rpm, clearance_um, interference_um), speed slowest, clearance fastest."""
        return [(n, c, i) for n in self.speeds_rpm for i in self.interferences_um
                for c in self.clearances_um]

    def index(self, point) -> tuple:
        """(speed, clearance, interference) indices of a grid point."""
        n, c, i = point_key(point)
        return (self.speeds_rpm.index(n), self.clearances_um.index(c),
                self.interferences_um.index(i))

    def as_dict(self) -> dict:
        return {'speed_rpm': list(self.speeds_rpm), 'clearance_um': list(self.clearances_um),
                'interference_um': list(self.interferences_um)}


def _field(axis: str) -> str:
    return {'speed_rpm': 'speeds_rpm', 'clearance_um': 'clearances_um',
            'interference_um': 'interferences_um'}[axis]


def _check_axis(axis: str, flag: str, values) -> tuple:
    try:
        vals = [float(v) for v in values]
    except (TypeError, ValueError):
        raise ValueError(f'{flag}: values {values!r} are not numbers') from None
    if not vals:
        raise ValueError(f'{flag}: empty grid (no values)')
    lo, hi, unit, _ = INPUT_RANGES[axis]
    for v in vals:
        try:
            check_range(axis, v)
        except ValueError as e:
            raise ValueError(f'{flag}: {e}') from None
    if axis == 'speed_rpm' and vals[0] <= 0:
        raise ValueError(f'{flag}: speed_rpm={vals[0]:g} must be > 0 (the section and the 1X '
                         f'fit are once per revolution); allowed range above 0 to {hi:g} {unit}')
    vals = [round(v, DECIMALS) for v in vals]
    if any(b <= a for a, b in zip(vals, vals[1:])):
        raise ValueError(f'{flag}: values must be strictly increasing, got '
                         f'{", ".join(f"{v:g}" for v in vals[:8])}'
                         f'{" ..." if len(vals) > 8 else ""}')
    return tuple(vals)


def from_ranges(speed_rpm=DEFAULT_SPEED_RPM, clearance_um=DEFAULT_CLEARANCE_UM,
                interference_um=DEFAULT_INTERFERENCE_UM) -> Grid:
    """A Grid from three (start, stop, step) triples in rpm / um (stop included)."""
    axes = {}
    for axis, triple in (('speed_rpm', speed_rpm), ('clearance_um', clearance_um),
                         ('interference_um', interference_um)):
        flag = AXES[axis]
        if triple is None or len(triple) != 3:
            raise ValueError(f'{flag}: give START STOP STEP, got {triple!r}')
        axes[axis] = frange(*triple, flag=flag)
    return Grid(axes['speed_rpm'], axes['clearance_um'], axes['interference_um'])


def point_key(point) -> tuple:
    """(speed_rpm, clearance_um, interference_um) rounded as grid values are: a dict key."""
    return tuple(round(float(v), DECIMALS) for v in point)


def check_model_domain(model, grid: Grid) -> None:
    """Refuse a grid whose clearances close a bore at some speed (the clearance model's
    ValueError, naming --clearance-um), before anything runs."""
    from ...core.params import OperatingPoint
    from ...core.stiffness import check_clearance_domain
    for n in (grid.speeds_rpm[0], grid.speeds_rpm[-1]):
        for c in grid.clearances_um:
            try:
                check_clearance_domain(model, OperatingPoint(n * RPM, c * UM,
                                                             grid.interferences_um[0] * UM))
            except ValueError as e:
                raise ValueError(f'--clearance-um: {e}') from None


__all__ = ['Grid', 'from_ranges', 'frange', 'point_key', 'check_model_domain',
           'DEFAULT_SPEED_RPM', 'DEFAULT_CLEARANCE_UM', 'DEFAULT_INTERFERENCE_UM']
