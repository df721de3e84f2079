"""Support stiffness and damping of both sides: the fit models combined (Eqs. 6, 18, Sec. 2.3).

What the dynamics needs per side: K_r (inner rings, from the interference fit) with its damping
C_r = eta K_r / omega, and K_b (outer rings in the bore, from the clearance fit) with
C_b = beta_b K_b. K_b is only the small-motion tangent at the static point: the dynamics uses the
full nonlinear contact law of :mod:`.clearance`; K_b sets the pedestal damping and the step-size
limit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .clearance import effective_clearance, outer_ring_state
from .interference import inner_ring_stiffness, inner_ring_stiffness_table
from .params import OperatingPoint, SpindleModel

SIDES = ('left', 'right')


@dataclass(frozen=True)
class SupportStiffness:
    """One side's support at an operating point, SI."""

    side: str
    bearing: str
    clearance: float          # effective radial clearance C (Eq. 1), m
    k_outer: float            # one bearing's outer-ring stiffness k_b, N/m (Fig. 3)
    k_inner: float            # one bearing's inner-ring stiffness k_r, N/m (Fig. 6)
    K_b: float                # support (combined) outer-ring stiffness, N/m (Eq. 6)
    K_r: float                # support (combined) inner-ring stiffness, N/m (Eq. 18)
    C_b: float                # pedestal damping, N s/m
    C_r: float                # inner-ring damping, N s/m


def inner_damping(model: SpindleModel, K_r: float, speed: float) -> float:
    """C_r = eta K_r / omega (paper's 0.01 K_r omega read with consistent units, notes point 5).

    At standstill the loss factor has no frequency to refer to: below 100 rad/s (~950 rpm) the
    value at 100 rad/s is used, so C_r stays finite.
    """
    return model.inner_loss_factor * K_r / max(abs(speed), 100.0)


def support_stiffness(model: SpindleModel, side: str, op: OperatingPoint,
                      k_inner: float | None = None) -> SupportStiffness:
    """Both fits of one side at ``op`` (speed, C_0, Delta I); ``k_inner``: one bearing's
    inner-ring stiffness when already known (interpolated from a table), else solved."""
    outer = outer_ring_state(model, side, op.clearance, op.speed)
    k_r = (inner_ring_stiffness(model, side, op.interference, op.speed) if k_inner is None
           else k_inner)
    K_b, K_r = model.combine(outer.stiffness), model.combine(k_r)
    return SupportStiffness(side=side, bearing=model.bearing(side).name,
                            clearance=outer.clearance, k_outer=outer.stiffness, k_inner=k_r,
                            K_b=K_b, K_r=K_r, C_b=model.outer_beta * K_b,
                            C_r=inner_damping(model, K_r, op.speed))


@dataclass(frozen=True)
class StiffnessTable:
    """One-bearing stiffness over speed x fit for both sides, SI (for sweeps and the node)."""

    speeds: np.ndarray            # rad/s, (S,)
    clearances: np.ndarray        # C_0, m, (C,)
    interferences: np.ndarray     # Delta I, m, (I,)
    k_outer: dict                 # side -> (S, C) N/m
    k_inner: dict                 # side -> (S, I) N/m

    def inner(self, side: str, speed: float, interference: float) -> float:
        """k_r by bilinear interpolation (speed, interference)."""
        return _bilinear(self.speeds, self.interferences, self.k_inner[side], speed,
                         interference)

    def outer(self, side: str, speed: float, clearance: float) -> float:
        return _bilinear(self.speeds, self.clearances, self.k_outer[side], speed, clearance)


def _bilinear(xs, ys, table, x, y):
    def locate(grid, v):
        if grid.size == 1:
            return 0, 0, 0.0
        i = int(np.clip(np.searchsorted(grid, v) - 1, 0, grid.size - 2))
        t = (v - grid[i]) / (grid[i + 1] - grid[i])
        return i, i + 1, float(np.clip(t, 0.0, 1.0))
    i0, i1, tx = locate(xs, x)
    j0, j1, ty = locate(ys, y)
    a = table[i0, j0] * (1 - ty) + table[i0, j1] * ty
    b = table[i1, j0] * (1 - ty) + table[i1, j1] * ty
    return float(a * (1 - tx) + b * tx)


def stiffness_table(model: SpindleModel, speeds, clearances, interferences) -> StiffnessTable:
    """Tabulate k_b and k_r of one bearing of each side (Figs. 3 and 6 over a grid)."""
    speeds = np.asarray(speeds, dtype=float)
    clearances = np.asarray(clearances, dtype=float)
    interferences = np.asarray(interferences, dtype=float)
    k_outer, k_inner = {}, {}
    for side in SIDES:
        k_outer[side] = np.array([[outer_ring_state(model, side, c, w).stiffness
                                   for c in clearances] for w in speeds])
        k_inner[side] = np.asarray(inner_ring_stiffness_table(model, side, interferences,
                                                              speeds))
    return StiffnessTable(speeds, clearances, interferences, k_outer, k_inner)


def check_clearance_domain(model: SpindleModel, op: OperatingPoint) -> None:
    """Raise the clearance model's ValueError now if ``op`` closes a bore (both sides)."""
    for side in SIDES:
        effective_clearance(model, side, op.clearance, op.speed)


def side_of(model: SpindleModel, bearing: str) -> str:
    """'left' / 'right' for a bearing name, ValueError naming the allowed ones."""
    names = {model.front.name: 'left', model.rear.name: 'right'}
    if bearing not in names:
        raise ValueError(f'bearing={bearing!r}: allowed {", ".join(names)}')
    return names[bearing]


__all__ = ['SupportStiffness', 'StiffnessTable', 'support_stiffness', 'stiffness_table',
           'inner_damping', 'side_of', 'check_clearance_domain', 'SIDES']
