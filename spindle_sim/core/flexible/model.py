"""The flexible rotor as a :class:`~..rotor.RotorModel` (registered as ``'flexible'``).

Physical model (full size, before reduction), SI, y up, z from the probed shaft end:

* the shaft and its disks: the FE model of :mod:`.fe` (Timoshenko elements, rigid disks;
  M, Omega G, K), geometry from config/flexible_rotor.yaml (:mod:`.geometry`);
* every bearing row at its own station: a radial inner-ring spring k_row (x and y) with damper
  c_row from its shaft node to its support's outer ring. A support's K_r (Eq. 18 made explicit,
  :meth:`~..params.SpindleModel.combine`; the Jones model of :mod:`..interference` at the
  operating point) and its C_r = eta K_r / omega are split equally between its two rows. Two rows
  a distance s apart on an outer ring that does not tilt give the support a moment stiffness
  K_r s^2 / 4 (= 2 k_row (s/2)^2): the pair's spread, not a separate rotational spring;
* each support's outer rings: one mass m_b (the paper's 0.36 / 0.27 kg; the two rings of a pair
  clamped together) translating in x, y in its bore, with the lumped model's vector clearance
  contact (Eq. 3 with exponent 10/9, Eq. 5 in 2-D, thermal clearance of Eq. 1, tabulated as
  :func:`..clearance.support_table`; the bearings_per_support rings of the bore share it) and the
  pedestal damping C_b = beta_b K_b;
* gravity on every mass (consistent nodal loads); unbalance f = 20 g mm (the model's) at the
  planes of the geometry file, each with its share and phase.

Reduction (Craig-Bampton, the outer rings as the interface): the shaft DOFs are
q_s = Phi eta + Psi u_b, with Psi = -K_ss^-1 K_sb the static shapes of the shaft on its
inner-ring springs when a ring moves, and Phi the fixed-interface modes (shaft on its springs,
rings held) below RETAIN_FACTOR x ``cutoff_hz`` plus static-correction vectors for gravity
(x and y) and for
each unbalance plane (x and y), made M-orthogonal to the kept modes: the static deflection
under gravity and the quasi-static part of the unbalance response are exact. The ring DOFs
u_b stay physical. Finally the coordinates are changed (an exact, invertible map) so that the
first two are the shaft end's x and y: the default probe and the sweeps' extrema read them
directly (every station is a coordinate, exact at every operating point).
"""

from __future__ import annotations

import collections
import hashlib
import math
import threading
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np
from scipy.linalg import eigh, null_space
from scipy.optimize import fsolve

from ..clearance import TABLE_REACH, contact_law, support_force, support_table, table_layout
from ..dynamics import DIVERGENCE_LIMIT, STATUS_NAN, STEP_SAFETY
from ..rotor import RotorModel, register
from ..stiffness import SIDES, support_stiffness
from . import exponential as expo
from . import fe
from . import kernels as kr
from .geometry import Geometry, build_fe, load_geometry

RING_NAMES = ('x_bL', 'y_bL', 'x_bR', 'y_bR')
# fixed-interface modes are kept up to this multiple of cutoff_hz, the band in which the reduced
# model's frequencies are guaranteed (tested: within 0.5 % of the full FE model): the usual
# component-mode-synthesis rule (modes to 1.5-2x the band of interest)
RETAIN_FACTOR = 2.0
ZERO_MODE = 1e-6               # |lambda dt| below this: a rigid-body (zero) mode, RK4 exact
_BASES: dict = {}              # reduction bases by the content of what they depend on
_BASES_MAX = 16


@lru_cache(maxsize=4)
def _free_rotor(geometry: Geometry, model_key) -> fe.RotorFE:
    return build_fe(geometry, model_key[0])


class _Key:
    """Hashable wrapper so that the FE assembly is cached per (geometry, material)."""

    def __init__(self, model):
        self.model = model
        m = model.shaft_material
        self.key = (m.E, m.nu, m.rho)

    def __hash__(self):
        return hash(self.key)

    def __eq__(self, other):
        return self.key == other.key

    def __getitem__(self, i):
        return self.model


@dataclass(frozen=True)
class FlexSystem:
    """The reduced flexible rotor at one operating point (see the module docstring)."""

    params: np.ndarray            # packed scalars, kernels.P_NAMES
    AKC_T: np.ndarray             # (2n, n) (Minv [K C]) transposed: the kernels' layout
    AG_T: np.ndarray              # (n, n) (Minv G) transposed, per rad/s
    bg: np.ndarray                # (n,) Minv f_gravity
    Bu: np.ndarray                # (n, 2) unbalance planes
    Bb: np.ndarray                # (n, 4) ring forces
    tab_l: np.ndarray
    tab_r: np.ndarray
    speed: float
    # not used by the kernels: the linear algebra for equilibrium, modes and probes
    M: np.ndarray
    K: np.ndarray
    C: np.ndarray
    G: np.ndarray
    f_g: np.ndarray
    probes: dict                  # station -> (2, n) displacement rows
    law: tuple                    # (k, n, gc, hc, n_bearings, series) of the bore contact
    clearances: tuple             # effective C of (left, right)
    supports: tuple = ()          # SupportStiffness of (left, right)
    cutoff_hz: float = 0.0
    n_modes: int = 0              # shaft modes kept (below the cutoff)
    n_corrections: int = 0        # static-correction vectors
    # (n, 4) the bearing force pair (front x, y, rear x, y: +f on the shaft at the side's bearing
    # rows, -f on its outer ring) as accelerations: the external force input of
    # kernels.rk4_block (the rows' forces are in the span of the ring static modes Psi)
    Bd: np.ndarray | None = None
    # the exponential integrator's modal form (:func:`.exponential.modal_form`) about the rest
    # state, made by FlexibleRotor.prepare; None: not made yet; a str: refused (why), RK4 runs
    modal: object = None

    @property
    def n(self) -> int:
        return self.bg.shape[0]

    @property
    def kernel_args(self) -> tuple:
        return (self.params, self.AKC_T, self.AG_T, self.bg, self.Bu, self.Bb, self.tab_l,
                self.tab_r)


@dataclass(frozen=True)
class FullSystem:
    """The unreduced linear part (shaft FE + inner springs + rings), for checks and Campbell."""

    M: np.ndarray
    K: np.ndarray
    C: np.ndarray
    G: np.ndarray
    f_g: np.ndarray
    ring: np.ndarray              # indices of x_bL, y_bL, x_bR, y_bR
    shaft: np.ndarray             # indices of the shaft DOFs
    unbalance: np.ndarray         # (n, 2) unit unbalance load (x, y) of the base angle
    rotor: fe.RotorFE


def full_system(model, geometry: Geometry, supports, speed: float) -> FullSystem:
    """Shaft + disks + inner-ring springs + outer-ring masses (no bore contact), full size."""
    rotor = _free_rotor(geometry, _Key(model))
    ns = rotor.n_dof
    n = ns + 4
    M = np.zeros((n, n))
    K = np.zeros((n, n))
    C = np.zeros((n, n))
    G = np.zeros((n, n))
    M[:ns, :ns] = rotor.M
    K[:ns, :ns] = rotor.K
    G[:ns, :ns] = rotor.G
    f = np.zeros(n)
    f[:ns] = rotor.gravity_load(model.gravity)
    masses = (model.outer_ring_mass_left, model.outer_ring_mass_right)
    for s, (side, sup) in enumerate(zip(SIDES, supports)):
        rows = geometry.bearings[side]
        k_row, c_row = sup.K_r / len(rows), sup.C_r / len(rows)
        for zr in rows:
            node = rotor.mesh.node_at(zr)
            for w in (fe.X, fe.Y):
                i, j = rotor.dof(node, w), ns + 2 * s + w
                for mat, v in ((K, k_row), (C, c_row)):
                    mat[i, i] += v
                    mat[j, j] += v
                    mat[i, j] -= v
                    mat[j, i] -= v
        for w in (fe.X, fe.Y):
            j = ns + 2 * s + w
            M[j, j] = masses[s]
            C[j, j] += sup.C_b
        f[ns + 2 * s + fe.Y] = -masses[s] * model.gravity
    U = np.zeros((n, 2))
    for z, share, phase in geometry.unbalance_planes:
        node = rotor.mesh.node_at(z)
        rot = np.array([[math.cos(phase), -math.sin(phase)], [math.sin(phase), math.cos(phase)]])
        U[[rotor.dof(node, fe.X), rotor.dof(node, fe.Y)], :] += share * rot
    return FullSystem(M=M, K=K, C=C, G=G, f_g=f, ring=np.arange(ns, n), shaft=np.arange(ns),
                      unbalance=U, rotor=rotor)


def reduction_basis(full: FullSystem, cutoff_hz: float, n_modes: int | None = None
                    ) -> tuple[np.ndarray, int, int]:
    """(T, modes kept, correction vectors): q_full = T z, z = (eta, u_b).

    The lowest fixed-interface modes are kept: those below RETAIN_FACTOR x ``cutoff_hz``, or
    exactly the lowest ``n_modes`` when given (a rotor model keeps its basis size at every
    operating point, so that a mode moving across the retention frequency as the inner-ring
    stiffness changes never changes the system's size)."""
    s, b = full.shaft, full.ring
    Kss, Mss = full.K[np.ix_(s, s)], full.M[np.ix_(s, s)]
    h = hashlib.blake2b(digest_size=16)
    for a in (Kss, Mss, full.K[np.ix_(s, b)], full.unbalance[s]):
        h.update(np.ascontiguousarray(a).tobytes())
    key = (h.digest(), float(cutoff_hz), n_modes)
    hit = _BASES.get(key)
    if hit is not None:       # a clearance ramp: the shaft on its inner springs is unchanged
        return hit[0].copy(), hit[1], hit[2]
    out = _reduction_basis(full, Kss, Mss, cutoff_hz, n_modes)
    _BASES[key] = out
    while len(_BASES) > _BASES_MAX:
        _BASES.pop(next(iter(_BASES)))
    return out[0].copy(), out[1], out[2]


def _reduction_basis(full, Kss, Mss, cutoff_hz, n_modes):
    s, b = full.shaft, full.ring
    Psi = -np.linalg.solve(Kss, full.K[np.ix_(s, b)])
    w2, Phi = eigh(Kss, Mss)
    if n_modes is None:
        keep = np.sqrt(np.clip(w2, 0, None)) / (2 * math.pi) < RETAIN_FACTOR * cutoff_hz
    else:
        keep = np.arange(w2.size) < int(n_modes)      # eigh: ascending
    Phi = Phi[:, keep]
    # static corrections: gravity in y and (the same shape) in x, each unbalance plane's x and y
    ones_x = np.zeros(len(s))
    ones_x[fe.X::fe.NODE_DOF] = 1.0
    ones_y = np.zeros(len(s))
    ones_y[fe.Y::fe.NODE_DOF] = 1.0
    loads = [Mss @ ones_x, Mss @ ones_y, full.unbalance[s, 0], full.unbalance[s, 1]]
    X = np.linalg.solve(Kss, np.column_stack(loads))
    X -= Phi @ (Phi.T @ (Mss @ X))                  # M-orthogonal to the kept modes
    # M-orthonormalise and drop what the kept modes already hold
    mx = X.T @ Mss @ X
    ev, V = np.linalg.eigh(mx)
    good = ev > 1e-12 * max(ev.max(), 1e-300)
    X = X @ V[:, good] / np.sqrt(ev[good])
    basis = np.column_stack([Phi, X])
    nb = len(b)
    T = np.zeros((len(s) + nb, basis.shape[1] + nb))
    T[np.ix_(s, np.arange(basis.shape[1]))] = basis
    T[np.ix_(s, basis.shape[1] + np.arange(nb))] = Psi
    T[np.ix_(b, basis.shape[1] + np.arange(nb))] = np.eye(nb)
    return T, int(keep.sum()), int(good.sum())


def _probe_rows(full: FullSystem, geometry: Geometry) -> dict:
    m = full.rotor.mesh
    rows = {}
    for name, z in geometry.stations.items():
        node = m.node_at(z)
        r = np.zeros((2, full.M.shape[0]))
        r[0, full.rotor.dof(node, fe.X)] = 1.0
        r[1, full.rotor.dof(node, fe.Y)] = 1.0
        rows[name] = r
    return rows


def _bearing_pair(full: FullSystem, geometry: Geometry) -> np.ndarray:
    """(n_full, 4) loads of a unit bearing force pair per side and axis: +1 shared evenly by
    the side's bearing rows on the shaft, -1 on its outer ring."""
    rotor = full.rotor
    F = np.zeros((full.M.shape[0], 4))
    for s, side in enumerate(SIDES):
        rows = geometry.bearings[side]
        for zr in rows:
            node = rotor.mesh.node_at(zr)
            for w in (fe.X, fe.Y):
                F[rotor.dof(node, w), 2 * s + w] += 1.0 / len(rows)
        for w in (fe.X, fe.Y):
            F[full.ring[2 * s + w], 2 * s + w] -= 1.0
    return F


def reduce(model, geometry: Geometry, supports, speed: float, tables: bool = True,
           n_modes: int | None = None) -> FlexSystem:
    """The reduced system (see the module docstring) at ``speed`` with ``supports``; ``n_modes``
    fixes the number of shaft modes kept (:func:`reduction_basis`)."""
    full = full_system(model, geometry, supports, speed)
    T, n_modes, n_corr = reduction_basis(full, geometry.cutoff_hz, n_modes)
    rows = _probe_rows(full, geometry)
    # change of coordinates z' = S z: the first 2 x (stations) are the stations' (x, y), so
    # that every probe is a coordinate whatever the operating point's basis
    nr = T.shape[1]
    nq = nr - 4
    P = np.vstack([r for r in rows.values()]) @ T
    if np.linalg.matrix_rank(P[:, :nq]) < P.shape[0]:
        raise ValueError(f'{len(rows)} probe stations need {P.shape[0]} independent shaft '
                         f'coordinates; the reduction keeps {nq}: raise cutoff_hz')
    comp = null_space(P[:, :nq]).T
    S = np.zeros((nr, nr))
    S[:P.shape[0]] = P
    S[P.shape[0]:nq, :nq] = comp
    S[nq:, nq:] = np.eye(4)
    T = T @ np.linalg.inv(S)
    M = T.T @ full.M @ T
    K = T.T @ full.K @ T
    C = T.T @ full.C @ T
    G = T.T @ full.G @ T
    f_g = T.T @ full.f_g
    U = T.T @ full.unbalance
    if model.unbalance_phase:  # the kernels' angle is the shaft's; the unbalance is ahead of it
        c, s = math.cos(model.unbalance_phase), math.sin(model.unbalance_phase)
        U = U @ np.array([[c, -s], [s, c]])
    M = 0.5 * (M + M.T)
    K = 0.5 * (K + K.T)
    Minv = np.linalg.inv(M)
    Bring = np.zeros((nr, 4))
    Bring[nq:, :] = np.eye(4)                         # ring coordinates are physical
    Bd = Minv @ (T.T @ _bearing_pair(full, geometry))
    law = contact_law(model)
    k, n_exp, gc, hc, nb, series = law
    p = np.zeros(len(kr.P_NAMES))
    p[kr.I_UNBALANCE] = model.unbalance
    tabs = []
    for s_, (cs_i, cs2_i, ihs_i, smax_i) in enumerate(
            ((kr.I_CS_L, kr.I_CS2_L, kr.I_IHS_L, kr.I_SMAX_L),
             (kr.I_CS_R, kr.I_CS2_R, kr.I_IHS_R, kr.I_SMAX_R))):
        cs, hs, tab = support_table(supports[s_].clearance, k, n_exp, gc, hc, nb, series, tables)
        p[cs_i], p[cs2_i], p[ihs_i] = cs, cs * cs, 1.0 / hs
        p[smax_i] = hs * table_layout(cs)[1]
        tabs.append(tab)
    return FlexSystem(
        params=p, AKC_T=np.ascontiguousarray((Minv @ np.hstack([K, C])).T),
        AG_T=np.ascontiguousarray((Minv @ G).T), bg=Minv @ f_g, Bu=np.ascontiguousarray(Minv @ U),
        Bb=np.ascontiguousarray(Minv @ Bring), Bd=np.ascontiguousarray(Bd), tab_l=tabs[0],
        tab_r=tabs[1], speed=speed, M=M, K=K, C=C, G=G, f_g=f_g,
        probes={name: r @ T for name, r in rows.items()}, law=law,
        clearances=tuple(sp.clearance for sp in supports), supports=tuple(supports),
        cutoff_hz=geometry.cutoff_hz, n_modes=n_modes, n_corrections=n_corr)


def bore_forces(system: FlexSystem, z: np.ndarray) -> np.ndarray:
    """(n,) generalised bore forces (exact law) at coordinates ``z``."""
    k, n_exp, gc, hc, nb, series = system.law
    f = np.zeros(system.n)
    r = system.n - 4
    for s in range(2):
        f[r + 2 * s], f[r + 2 * s + 1] = support_force(z[r + 2 * s], z[r + 2 * s + 1],
                                                       system.clearances[s], k, n_exp, gc, hc,
                                                       nb, series)
    return f


def contact_tangent(system: FlexSystem, z: np.ndarray) -> np.ndarray:
    """(n, n) tangent stiffness -dF_bore/dz of the bore contacts at ``z`` (central diff.)."""
    Kc = np.zeros((system.n, system.n))
    r = system.n - 4
    h = 1e-10
    for j in range(r, system.n):
        zp, zm = z.copy(), z.copy()
        zp[j] += h
        zm[j] -= h
        Kc[:, j] = -(bore_forces(system, zp) - bore_forces(system, zm)) / (2 * h)
    return Kc


def static_equilibrium(system: FlexSystem) -> np.ndarray:
    """Coordinates z where gravity balances the springs and the bore contacts."""
    n = system.n
    r = n - 4
    w = float(np.max(np.abs(system.f_g)))

    def residual(u):
        z = u * 1e-6
        return (system.K @ z - system.f_g - bore_forces(system, z)) / w

    # start: rings resting on the bottom of their bores, shaft sagging on its springs
    z0 = np.zeros(n)
    z0[r + 1] = -(system.clearances[0] * (system.law[4] if system.law[5] else 1) + 0.3e-6)
    z0[r + 3] = -(system.clearances[1] * (system.law[4] if system.law[5] else 1) + 0.3e-6)
    q = np.arange(r)
    z0[q] = np.linalg.solve(system.K[np.ix_(q, q)], system.f_g[q] -
                            system.K[np.ix_(q, np.arange(r, n))] @ z0[r:])
    sol, _, _, msg = fsolve(residual, z0 * 1e6, full_output=True, xtol=1e-13)
    res = residual(sol) * w
    if np.max(np.abs(res)) > 1e-6 * w:
        raise ValueError(f'static equilibrium of the flexible rotor not found: {msg} '
                         f'(residual {np.max(np.abs(res))} N)')
    return sol * 1e-6


def state_matrix(system: FlexSystem, z: np.ndarray, speed: float | None = None,
                 damping: bool = True) -> np.ndarray:
    """Linearised state matrix (2n x 2n) about coordinates ``z`` (contact tangent included)."""
    w = system.speed if speed is None else speed
    n = system.n
    Minv = np.linalg.inv(system.M)
    Kt = system.K + contact_tangent(system, z)
    Ct = (system.C if damping else 0.0 * system.C) + w * system.G
    return np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ Kt, -Minv @ Ct]])


def _stability(lam: np.ndarray, dt: float) -> float:
    """RK4's largest amplification |R(lam dt)|. Eigenvalues with |lam dt| < ZERO_MODE are left
    out: a free outer ring (rattling in a wide bore, no contact at the linearisation point) has
    a zero eigenvalue whose rounding (|R| = 1 + 1e-11) would otherwise fail every step size and
    ask for the most substeps (16x the work) although RK4 is exact there to O(z^5)."""
    z = lam * dt
    z = z[np.abs(z) >= ZERO_MODE]
    return float(np.max(np.abs(1 + z + z ** 2 / 2 + z ** 3 / 6 + z ** 4 / 24)))


def _max_step(lam: np.ndarray) -> float:
    lo, hi = 0.0, 1e-3
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if _stability(lam, mid) <= 1.0 + 1e-12:
            lo = mid
        else:
            hi = mid
    return lo


def step_limits(system: FlexSystem, z: np.ndarray) -> tuple[float, float]:
    """(modes limit, full limit) of RK4 on the linearised system, as the lumped model's."""
    modes = np.linalg.eigvals(state_matrix(system, z, damping=False))
    full = np.linalg.eigvals(state_matrix(system, z))
    return _max_step(modes), _max_step(full)


class FlexibleDiverged(ValueError):
    def __init__(self, status: int, time: float, state: np.ndarray):
        what = 'NaN/inf in the state' if status == STATUS_NAN else (
            f'a displacement beyond {DIVERGENCE_LIMIT * 1e3:g} mm or an outer ring pressed '
            f'more than {TABLE_REACH * 1e6:g} um into its bore')
        n = len(state) // 2
        um = ', '.join(f'{v * 1e6:.4g}' for v in (*state[:2], *state[n - 4:n]))
        super().__init__(f'simulation diverged at t={time:.6g} s: {what}; last good positions '
                         f'(x, y at the shaft end, x_bL, y_bL, x_bR, y_bR) = ({um}) um')
        self.status = status
        self.time = time
        self.state = state


@register
class FlexibleRotor(RotorModel):
    """FE Timoshenko shaft with disks, bearings at their stations, outer rings in their bores.

    ``geometry``: a :class:`.geometry.Geometry` (default: config/flexible_rotor.yaml);
    ``model``: the SpindleModel at whose nominal point the retained modes are counted (default:
    the configured one)."""

    name = 'flexible'
    integrators = ('exponential', 'rk4')
    integrator = 'exponential'
    unbalance_index = kr.I_UNBALANCE

    def __init__(self, geometry: Geometry | None = None, model=None,
                 integrator: str = 'exponential', dense: bool = True):
        self.use_integrator(integrator)
        self.dense = dense          # the exponential integrator's longer step where it is safe
        self._modal = collections.OrderedDict()      # id(system) -> (system, modal form)
        self._modal_lock = threading.Lock()
        self.geometry = geometry or _default_geometry()
        self.stations = tuple(self.geometry.stations)
        self._size_model = model
        self._size = None
        self._dof_names = None

    def __getstate__(self):
        """Pickled (Dask workers) without its lock and its cache of modal forms."""
        state = dict(self.__dict__)
        state['_modal'] = collections.OrderedDict()
        del state['_modal_lock']
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._modal_lock = threading.Lock()

    def _nominal(self) -> tuple[int, int]:
        """(coordinates, shaft modes kept) at the nominal point; counted (a reduction) on first
        use, not by the constructor: checking a station name needs no reduction."""
        if self._size is None:
            self._size = _nominal_size(self.geometry, self._size_model)
        return self._size

    @property
    def n_modes(self) -> int:
        """The shaft modes kept at every operating point (the basis size is fixed)."""
        return self._nominal()[1]

    @property
    def dof_names(self) -> tuple:
        """The coordinates' names (made once, on first use)."""
        if self._dof_names is None:
            n = self._nominal()[0]
            names = tuple(f'{a}_{st}' for st in self.stations for a in 'xy')
            self._dof_names = (names + tuple(f'q{i}' for i in range(len(names), n - 4))
                               + RING_NAMES)
        return self._dof_names

    # -- building -------------------------------------------------------------------------
    def build(self, model, op, inner=None) -> FlexSystem:
        return self._fit(reduce(model, self.geometry, self._supports(model, op, inner),
                                op.speed, n_modes=self.n_modes))

    def _fit(self, system: FlexSystem) -> FlexSystem:
        # the modes kept are fixed (n_modes); only the static corrections could differ, if an
        # operating point made one of them dependent on the modes (never seen: a bug then)
        if system.n != len(self.dof_names):
            raise ValueError(f'the flexible rotor has {system.n - 4} shaft coordinates at '
                             f'this operating point ({system.n_modes} modes, '
                             f'{system.n_corrections} static corrections), '
                             f'{len(self.dof_names) - 4} at the nominal one')
        return system

    def build_many(self, model, ops, tables: bool = True) -> list:
        from ..interference import inner_ring_stiffness_table
        from ..stiffness import StiffnessTable
        ops = list(ops)
        speeds = np.unique([op.speed for op in ops])
        interferences = np.unique([op.interference for op in ops])
        k_in = {s: inner_ring_stiffness_table(model, s, interferences, speeds) for s in SIDES}
        table = StiffnessTable(speeds, np.zeros(1), interferences, {}, k_in)
        return [self._fit(reduce(model, self.geometry, self._supports(
            model, op, lambda side, w, op=op: table.inner(side, w, op.interference)),
            op.speed, tables, n_modes=self.n_modes)) for op in ops]

    # -- statics and linearisation -----------------------------------------------------------
    def equilibrium(self, system) -> np.ndarray:
        return np.concatenate([static_equilibrium(system), np.zeros(system.n)])

    def start_state(self, system, start: str, rest=None) -> np.ndarray:
        if start == 'equilibrium':
            return self.equilibrium(system) if rest is None else np.array(rest, dtype=float)
        if start == 'centre':
            return np.zeros(2 * system.n)
        raise ValueError(f'start={start!r}: allowed equilibrium, centre')

    def natural_frequencies(self, system, rest) -> np.ndarray:
        lam = np.linalg.eigvals(state_matrix(system, np.asarray(rest)[:system.n]))
        return np.sort(np.abs(lam.imag[lam.imag > 0])) / (2 * math.pi)

    def check_step(self, system, rest, dt: float) -> None:
        z = np.asarray(rest)[:system.n]
        modes, full = step_limits(system, z)
        allowed = min(modes / STEP_SAFETY, full)
        if not dt <= allowed:
            f = self.natural_frequencies(system, rest)[-1]
            raise ValueError(f'step_s={dt:g} is too large: the highest retained mode '
                             f'({f:.0f} Hz; shaft modes below {system.cutoff_hz:g} Hz kept) or '
                             f'the damping allow steps up to {allowed:.3g} s (safety factor '
                             f'{STEP_SAFETY:g} on the modes) at '
                             f'{system.speed * 30 / math.pi:g} rpm')

    def substeps(self, system, rest, sample_period: float, most: int) -> int:
        z = np.asarray(rest)[:system.n]
        modes = np.linalg.eigvals(state_matrix(system, z, damping=False))
        full = np.linalg.eigvals(state_matrix(system, z))
        for s in range(1, most + 1):
            dt = sample_period / s
            if (_stability(modes, STEP_SAFETY * dt) <= 1.0 + 1e-12 and
                    _stability(full, dt) <= 1.0 + 1e-12):
                return s
        return most

    # -- running -------------------------------------------------------------------------------
    def prepare(self, system, rest, dt: float | None = None) -> FlexSystem:
        """``system`` with its modal form about ``rest`` when the exponential integrator runs
        (a form that cannot be made is kept as the reason: that system runs RK4); with ``dt``
        also the choice of its internal step (:func:`.exponential.dense_factor`)."""
        if self.integrator != 'exponential':
            return system
        if system.modal is None:
            try:
                modal = expo.modal_form(system, rest)
            except (ValueError, np.linalg.LinAlgError) as e:
                modal = f'exponential integrator refused: {e}'
            system = replace(system, modal=modal)
        if dt is not None and self.dense and isinstance(system.modal, expo.ModalForm) and \
                expo.step_allowed(system.modal, dt):
            expo.dense_factor(_with_tables(system), system.modal, rest, dt)
        return system

    def modal(self, system):
        """The modal form the exponential integrator uses for ``system`` (made about its static
        equilibrium if :meth:`prepare` did not), or None where it is refused (RK4 runs)."""
        m = system.modal
        if m is None:
            with self._modal_lock:
                hit = self._modal.get(id(system))
            if hit is not None and hit[0] is system:
                m = hit[1]
            else:
                m = self.prepare(system, self.equilibrium(_with_tables(system))).modal
                with self._modal_lock:
                    self._modal[id(system)] = (system, m)
                    while len(self._modal) > 16:
                        self._modal.popitem(last=False)
        return m if isinstance(m, expo.ModalForm) else None

    def runs_exponential(self, system, dt: float) -> bool:
        """Whether a step ``dt`` on ``system`` runs the exponential integrator (else RK4)."""
        if self.integrator != 'exponential':
            return False
        m = self.modal(system)
        return m is not None and expo.step_allowed(m, dt)

    def new_history(self):
        return expo.History() if self.integrator == 'exponential' else None

    def internal_step(self, system, dt: float) -> tuple[int, str]:
        """(k, why): the exponential integrator's internal step is k dt, its dense output in
        between (k 1: why it is not longer). Decided by :meth:`prepare` with ``dt`` (the retune
        worker's exact builds), never on the integrating thread: undecided is 1."""
        m = self.modal(system) if self.integrator == 'exponential' else None
        if m is None or not self.dense:
            return 1, 'not the exponential integrator, or dense output off'
        return m._coef.get(('dense-factor', dt), (1, f'not checked for the step {dt:g} s '
                                                     '(prepare with dt decides)'))

    def integrate(self, y, dt, nsteps, phase0, omega, alpha, system, out, stride,
                  history=None, force=None, rows=None):
        if force is not None and not force.shape[0]:
            force = None
        if self.runs_exponential(system, dt):
            # the longer step: in runs that carry a history (the engine's), at the system's own
            # constant speed (where it was checked), not in a ramp, and not with an external
            # force (its check ran without one; with a defect's pulses the 20 us step is 1.5e-4
            # of the orbit off RK4 at 1 us, the 10 us one 1.0e-5: test_exponential_forced)
            k = (self.internal_step(system, dt)[0] if history is not None and alpha == 0.0
                 and omega == system.speed and force is None else 1)
            if nsteps % k:
                k = 1
            return expo.integrate(y, dt, nsteps, phase0, omega, alpha, system,
                                  self.modal(system), out, stride, history, k, force,
                                  max(1, stride), rows)
        if rows is not None:                    # RK4 makes every state: the rows taken
            return self._rows_of(self.integrate, rows, out, y, dt, nsteps, phase0, omega,
                                 alpha, system, stride, history, force)
        if force is not None:
            return kr.rk4_block(y, dt, nsteps, phase0, omega, alpha, *system.kernel_args, out,
                                stride, force, max(1, stride), system.Bd)
        return kr.rk4_block(y, dt, nsteps, phase0, omega, alpha, *system.kernel_args, out,
                            stride)

    def integrator_cached(self) -> bool | None:
        from ..rotor import kernel_cached
        kernels = (kr.rk4_block,) + ((expo.exp_block,) if self.integrator == 'exponential'
                                     else ())
        found = [kernel_cached(k) for k in kernels]
        return None if None in found else all(found)

    def good_rows(self, steps: int, stride: int) -> int:
        return ((steps - 1) // kr.CHECK) * kr.CHECK // stride

    def diverged(self, status: int, time: float, state) -> ValueError:
        return FlexibleDiverged(status, time, np.array(state))

    def run_cases(self, systems, starts, n_rev: int, n_skip: int, dt: float, threads=None):
        """Poincare runs of many cases on a thread pool (the kernel releases the GIL)."""
        from concurrent.futures import ThreadPoolExecutor
        import os
        if not 0 <= n_skip < n_rev:
            raise ValueError(f'n_skip={n_skip} must be in 0 to n_rev - 1 = {n_rev - 1}')
        S = len(systems)
        n = len(self.dof_names)
        sections = np.zeros((S, n_rev - n_skip, 2 * n))
        extrema = np.zeros((S, 3, n))          # min, max, mean of each position
        status = np.zeros(S, dtype=np.int64)
        steps = np.zeros(S, dtype=np.int64)
        if any(s.speed <= 0 for s in systems):
            raise ValueError('speed_rpm must be > 0 for a once-per-revolution section')

        def one(i):
            s = _with_tables(systems[i])
            y = np.array(starts[i], dtype=float)
            if self.runs_exponential(s, dt):
                st, done = expo.poincare(y, dt, s.speed, 0.0, n_rev, n_skip, s, self.modal(s),
                                       sections[i], extrema[i])
            else:
                st, done = kr.poincare_run(y, dt, s.speed, 0.0, n_rev, n_skip, *s.kernel_args,
                                           sections[i], extrema[i])
            status[i], steps[i] = st, done
            if st != 0:
                sections[i][:] = np.nan
                extrema[i][:] = np.nan

        workers = int(threads) if threads else (os.cpu_count() or 1)
        with ThreadPoolExecutor(max(1, min(workers, S))) as ex:
            list(ex.map(one, range(S)))
        return sections, extrema, status, steps

    def continue_cases(self, systems, starts, dt: float, nsteps, strides, threads=None):
        """The interface's continuation, with the tables filled where the systems were built
        without them (as :meth:`run_cases` does)."""
        systems = [_with_tables(s) for s in systems]
        return super().continue_cases(systems, starts, dt, nsteps, strides, threads)

    # -- the probe -------------------------------------------------------------------------------
    def probe(self, states: np.ndarray, station: str | None = None) -> np.ndarray:
        i = self.probe_index(station)
        return states[:, i:i + 2]


def _with_tables(system: FlexSystem) -> FlexSystem:
    """``system``, its bore-force tables filled if it was built without them (tables=False)."""
    if system.tab_l.shape[0]:
        return system
    k, n_exp, gc, hc, nb, series = system.law
    tabs = [support_table(c, k, n_exp, gc, hc, nb, series)[2] for c in system.clearances]
    return replace(system, tab_l=tabs[0], tab_r=tabs[1])


@lru_cache(maxsize=2)
def _default_geometry() -> Geometry:
    return load_geometry()


@lru_cache(maxsize=8)
def _nominal_size(geometry: Geometry, model=None) -> tuple[int, int]:
    """(reduced size, shaft modes kept) for ``model`` (default: the configured one), counted
    by the retention frequency at a nominal point (10000 rpm, 4 µm, 10 µm). Every operating
    point then keeps that many modes, the lowest: a mode that the inner-ring stiffness moves
    across RETAIN_FACTOR x cutoff_hz stays (or stays out), the size never changes."""
    from ..params import RPM, UM, OperatingPoint, load_model
    model = load_model() if model is None else model
    op = OperatingPoint(speed=10000 * RPM, clearance=4 * UM, interference=10 * UM)
    sup = tuple(support_stiffness(model, side, op) for side in SIDES)
    system = reduce(model, geometry, sup, op.speed, tables=False)
    return system.n, system.n_modes


__all__ = ['FlexibleRotor', 'FlexSystem', 'FullSystem', 'full_system', 'reduce',
           'reduction_basis', 'static_equilibrium', 'state_matrix', 'contact_tangent',
           'bore_forces']
