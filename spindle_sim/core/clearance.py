"""Outer-ring clearance fit: thermal clearance (Eq. 1), ring-to-bore contact (Eqs. 2-5), stiffness.

The outer ring sits in its pedestal bore with a radial gap C. Displaced by r = |(x, y)| from the
bore centre, it penetrates the bore by delta(theta) = r cos(theta) - C over the arc
|theta| < arccos(C / r) (Eqs. 2, 4), the bore pushing back with Q = k delta^n per radian (Eq. 3,
read with Palmgren's line-contact exponent n = 10/9). The resultant (Eq. 5) points back along the
displacement, so the contact force is the *vector*

    F(x, y) = -F(r) (x, y) / r,   F(r) = k r^n G(C / r),
    G(s) = 2 int_0^acos(s) (cos t - s)^n cos t dt

and its tangent stiffness dF/dr = n k r^(n-1) H(C / r), H(s) = 2 int (cos t - s)^(n-1) cos^2 t dt.
With q = 1 - C/r = p/r (p = r - C the peak penetration), G = q^(n+1/2) g(q) and
H = q^(n-1/2) h(q) where g and h are smooth on [0, 1]: they are tabulated once per exponent as
Chebyshev series (relative error below 1e-12) and evaluated in compiled code, so the dynamics
can call the exact contact law at every integration step, for penetrations of nanometres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numba
import numpy as np
from scipy.integrate import quad

from .params import ClearanceClosedError, SpindleModel, check_range

_CHEB_DEGREE = 20


def _integral(q: float, a: float, p: int) -> float:
    """2 int_0^acos(s) (cos t - s)^a cos^p t dt, s = 1 - q, accurate at both ends."""
    s = 1.0 - q
    tm = math.acos(s)
    if tm == 0.0:
        return 0.0

    def smooth(t):
        d = tm - t
        ratio = (math.cos(t) - s) / d if d > 1e-300 else math.sin(tm)
        return ratio ** a * math.cos(t) ** p

    # (cos t - s)^a = ((cos t - s)/(tm - t))^a (tm - t)^a: quad's algebraic weight takes the edge.
    val, _ = quad(smooth, 0.0, tm, weight='alg', wvar=(0.0, a), epsabs=0.0, epsrel=1e-12,
                  limit=200)
    return 2.0 * val


@lru_cache(maxsize=8)
def contact_tables(exponent: float) -> tuple[np.ndarray, np.ndarray]:
    """Chebyshev coefficients of g(q) and h(q) on q in [0, 1] (argument 2q - 1)."""
    if not 0.0 < exponent <= 3.0:
        raise ValueError(f'contact exponent={exponent!r} is outside the allowed range 0 to 3')
    k = np.arange(_CHEB_DEGREE + 1)
    x = np.cos(np.pi * (k + 0.5) / (_CHEB_DEGREE + 1))     # Chebyshev nodes, no end points
    q = 0.5 * (x + 1.0)
    g = [_integral(qi, exponent, 1) / qi ** (exponent + 0.5) for qi in q]
    h = [_integral(qi, exponent - 1.0, 2) / qi ** (exponent - 0.5) for qi in q]
    gc = np.polynomial.chebyshev.chebfit(x, g, _CHEB_DEGREE)
    hc = np.polynomial.chebyshev.chebfit(x, h, _CHEB_DEGREE)
    return gc.astype(np.float64), hc.astype(np.float64)


@numba.njit(cache=True, inline='always', error_model='numpy')
def _cheb(c, x):
    """Clenshaw evaluation of a Chebyshev series at x in [-1, 1]."""
    b0 = 0.0
    b1 = 0.0
    for j in range(c.shape[0] - 1, 0, -1):
        b0, b1 = 2.0 * x * b0 - b1 + c[j], b0
    return x * b0 - b1 + c[0]


@numba.njit(cache=True, error_model='numpy')
def radial_force(r, clearance, k, n, gc, hc):
    """Magnitude F(r) (N, pushing back) and tangent stiffness dF/dr (N/m) of Eq. (5)."""
    p = r - clearance
    if p <= 0.0:
        return 0.0, 0.0
    q = p / r
    x = 2.0 * q - 1.0
    rs = 1.0 / math.sqrt(r)
    f = k * p ** (n + 0.5) * rs * _cheb(gc, x)
    df = n * k * p ** (n - 0.5) * rs * _cheb(hc, x)
    return f, df


@numba.njit(cache=True, error_model='numpy')
def support_force(x, y, clearance, k, n, gc, hc, n_bearings, series):
    """Vector contact force (Fx, Fy) of the bore on a support's outer ring(s) at (x, y).

    ``n_bearings`` rings in one bore share the displacement (parallel); with ``series`` (the
    paper's printed Eq. 6) each of them takes the whole force and half the displacement.
    """
    r = math.hypot(x, y)
    if series:
        f, _ = radial_force(r / n_bearings, clearance, k, n, gc, hc)
    else:
        f, _ = radial_force(r, clearance, k, n, gc, hc)
        f *= n_bearings
    if f == 0.0:
        return 0.0, 0.0
    return -f * x / r, -f * y / r


def thermal_clearance_change(model: SpindleModel, side: str, speed: float) -> float:
    """Radial clearance change (m) from thermal growth at ``speed`` (Eq. 1, signs corrected).

    The pedestal bore grows by alpha_p dT_p (1 + nu_p) D and opens the gap; the outer ring grows
    by alpha_e dT_e D and closes it. Both are diametral: the radial gap changes by half.
    (Printed Eq. 1 has the two signs the other way round: reading notes, point 6.)
    """
    t = model.temperatures.at(speed)
    D = model.bearing(side).outer_D
    p, e = model.pedestal_material, model.ring_material
    return 0.5 * D * (p.alpha * t.pedestal * (1.0 + p.nu) - e.alpha * t.outer_ring)


def effective_clearance(model: SpindleModel, side: str, clearance: float, speed: float) -> float:
    """C of Eq. (1): fitted clearance C_0 plus thermal change; refused if it closes below 0
    (:class:`~spindle_sim.core.params.ClearanceClosedError`, a ValueError with the SI values)."""
    check_range('clearance', clearance, 0.0, math.inf, 'm')
    c = clearance + thermal_clearance_change(model, side, speed)
    if c < 0.0:
        raise ClearanceClosedError(clearance, speed, c)       # SI; the message is the edge's
    return c


def contact_law(model: SpindleModel):
    """(k, n, gc, hc, n_bearings, series) for the compiled contact functions."""
    gc, hc = contact_tables(model.contact_exponent)
    return (model.contact_k, model.contact_exponent, gc, hc, model.bearings_per_support,
            model.combination == 'paper')


@dataclass(frozen=True)
class OuterRingState:
    """Static operating point of one bearing's outer ring in its bore, SI."""

    clearance: float          # effective C (m)
    load: float               # radial load one bearing carries (N)
    displacement: float       # r: ring centre to bore centre (m)
    penetration: float        # r - C (m)
    contact_arc: float        # theta_max of Eq. (4) (rad)
    stiffness: float          # k_b = dF/dr of one bearing (N/m)


def solve_displacement(load: float, clearance: float, k: float, n: float, gc, hc) -> float:
    """The ring displacement r at which Eq. (5) carries ``load``: Newton on the penetration."""
    if load <= 0.0:
        return clearance
    # Start from the C = 0 closed form (always a lower bound on p) and iterate on log p.
    g1 = np.polynomial.chebyshev.chebval(1.0, gc)
    p = (load / (k * g1)) ** (1.0 / n)
    for _ in range(100):
        f, df = radial_force(clearance + p, clearance, k, n, gc, hc)
        step = (f - load) / df
        p_new = p - step
        if p_new <= 0.0:
            p_new = 0.5 * p
        if abs(p_new - p) <= 1e-13 * p:
            return clearance + p_new
        p = p_new
    raise ValueError(f'outer-ring contact: Newton did not converge for load={load:g} N, '
                     f'clearance={clearance:g} m')


def outer_ring_state(model: SpindleModel, side: str, clearance: float, speed: float,
                     load: float | None = None) -> OuterRingState:
    """Operating point and stiffness k_b of one outer ring (Fig. 3 quantity)."""
    k, n, gc, hc, _, _ = contact_law(model)
    c = effective_clearance(model, side, clearance, speed)
    if load is None:
        load = model.load_per_bearing(model.support_load(side))
    check_range('load', load, 0.0, math.inf, 'N')
    r = solve_displacement(load, c, k, n, gc, hc)
    _, df = radial_force(r, c, k, n, gc, hc)
    arc = 2.0 * math.acos(min(1.0, c / r)) if r > 0 else 0.0
    return OuterRingState(clearance=c, load=load, displacement=r, penetration=r - c,
                          contact_arc=arc, stiffness=df)


def outer_ring_stiffness(model: SpindleModel, side: str, clearance: float, speed: float) -> float:
    """k_b (N/m) of one bearing's outer ring at its static load (paper Fig. 3)."""
    return outer_ring_state(model, side, clearance, speed).stiffness


# --- tabulated support force for the integrator ------------------------------------------------
TABLE_STEP = 0.5e-9       # m: penetration per cell at a free play of TABLE_MIN_PLAY or more
TABLE_MIN_PLAY = 1e-6     # m: below this free play the cells are sized as for this one
TABLE_REACH = 4e-6        # m of penetration the table covers (~700 N on a support at C0 4 um,
#                           30x the static load); a ring pressed further into its bore is
#                           stopped as a diverged run (dynamics._status)


def table_layout(c_s: float) -> tuple[float, int]:
    """(h_s, cells) of the table in s = r^2 - c_s^2 for a support of free play ``c_s``."""
    h_s = 2.0 * max(c_s, TABLE_MIN_PLAY) * TABLE_STEP
    s_max = (c_s + TABLE_REACH) ** 2 - c_s ** 2
    return h_s, int(math.ceil(s_max / h_s))


@numba.njit(cache=True, error_model='numpy')
def fill_table(c_s, h_s, k, n, gc, hc, n_bearings, series, tab):
    """Fill ``tab`` (cells, 4) with the cubic Hermite cells of G = F(r) / r against
    s = r^2 - c_s^2 (cell width h_s) for a support of free play ``c_s``, contact law (k, n,
    gc, hc) and ``n_bearings`` rings (``series`` as in :func:`support_force`).

    Tabulating F / r against r^2 takes a square root and a division off the integrator's
    critical path: the bore force is then -G(x^2 + y^2 - c_s^2) (x, y) (:func:`table_force`).
    Compiled, so that parallel kernels can fill their own tables; the cell count comes from
    :func:`table_layout`.
    """
    ncell = tab.shape[0]
    g0 = 0.0
    d0 = 0.0
    c2 = c_s * c_s
    for i in range(ncell):
        r1 = math.sqrt(c2 + (i + 1) * h_s)
        if series:
            f1, df1 = radial_force(r1 / n_bearings, c_s / n_bearings, k, n, gc, hc)
            df1 /= n_bearings
        else:
            f1, df1 = radial_force(r1, c_s, k, n, gc, hc)
            f1 *= n_bearings
            df1 *= n_bearings
        g1 = f1 / r1
        d1 = (df1 - g1) / r1 / (2.0 * r1)       # dG/ds = dG/dr / (2 r)
        tab[i, 0] = g0
        tab[i, 1] = h_s * d0
        tab[i, 2] = 3.0 * (g1 - g0) - 2.0 * h_s * d0 - h_s * d1
        tab[i, 3] = 2.0 * (g0 - g1) + h_s * d0 + h_s * d1
        g0 = g1
        d0 = d1


def support_table(clearance: float, k: float, n: float, gc, hc, n_bearings: int,
                  series: bool, fill: bool = True) -> tuple[float, float, np.ndarray]:
    """(c_s, h_s, cells): the support's free play, cell width in r^2 and its table of F / r.

    The first cell starts at zero force and slope, as the exact law does for n > 1. With
    ``fill=False`` the table is returned empty (shape (0, 4)).
    """
    c_s = clearance * n_bearings if series else clearance
    h_s, cells = table_layout(c_s)
    tab = np.empty((cells if fill else 0, 4))
    if fill:
        fill_table(c_s, h_s, k, n, gc, hc, float(n_bearings), series, tab)
    return c_s, h_s, tab


@numba.njit(cache=True, inline='always', error_model='numpy',
            fastmath={'contract', 'arcp', 'reassoc', 'nsz'})
def table_force(x, y, c_s, c2, inv_h, tab, k, n, gc, hc, n_bearings, series):
    """Vector bore force (Fx, Fy) on a ring at (x, y) from the table.

    Past the table's reach the force is held at its last value: no function call may sit in
    the integrator's inner loop (it costs the loop its registers: 40 % of its speed), and a
    ring that far into its bore is stopped as diverged by the kernel's periodic check.

    Only x, y, c2, inv_h and tab are read. The others (c_s, k, n, gc, hc, n_bearings, series)
    are kept deliberately, not by oversight: with them dropped from here and from the kernels
    (rhs, _rk4_step, rk4_block, poincare_run) the RK4 loop runs 2.4x faster, but its rounding
    then depends on how it was compiled (fresh vs loaded from numba's cache inside the parallel
    _poincare_cases), and a design sweep on Dask workers no longer matches the local one bit
    for bit. Dropping them needs that settled first (issue 9).
    """
    s = x * x + y * y - c2
    if s <= 0.0:
        return 0.0, 0.0
    u = min(s * inv_h, tab.shape[0] - 1e-9)
    i = int(u)
    t = u - i
    g = tab[i, 0] + t * (tab[i, 1] + t * (tab[i, 2] + t * tab[i, 3]))
    return -g * x, -g * y
