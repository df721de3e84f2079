"""Exponential Adams integrator (4th order) of the reduced flexible rotor, in modal coordinates.

The reduced equations of :mod:`.kernels` (state y = (z, z'), 2n of them) are split as

    y' = L y + N(t, y),      L = [[0, I], [-Minv (K + Kc), -Minv (C + w_s G)]]

with L the linear part at the system's operating point: the reduced shaft and rings, the
gyroscopic term at the system's speed w_s, the inner-ring springs and dampers, and Kc the
tangent stiffness -dF_bore/dz of the bore contacts at the static rest
(:func:`.model.contact_tangent`).
The rest, in N, is what is not linear in the state:

    N = [0; Minv (f_g + U u(t) + B_ring (F_bore(z_ring) + Kc z_ring))]
        - (w(t) - w_s) [0; Minv G z']

u(t) = f (w^2 e_phi + alpha e_phi') the unbalance, F_bore the tabulated bore contact law (one
evaluation per step), and the last term the gyroscopic change when the actual speed w(t) is not
the system's (a speed ramp between two retunes). L = V diag(lambda) V^-1 (complex, the modes of
the linearised rotor); in modal coordinates q = V^-1 y every mode is a scalar equation

    q_k' = lambda_k q_k + N_k(t),      N_k = (V^-1 N)_k,

advanced exactly in its linear part, N by the cubic through its last four values (t_n, t_n-1,
t_n-2, t_n-3): the 4-step exponential Adams (exponential Adams-Bashforth) formula

    q_k(t + h) = e^(z) q_k(t) + h sum_{j=0..3} beta_j(z) N_k(t_n-j),   z = lambda_k h,
    beta_j(z) = sum_{m=0..3} a_jm m! phi_{m+1}(z),  phi_m(z) = int_0^1 e^((1-s) z) s^(m-1)
                                                         ds / (m-1)!,

a_jm the coefficients of the Lagrange polynomial of node -j on the nodes 0, -1, -2, -3 (z -> 0:
the Adams-Bashforth weights 55/24, -59/24, 37/24, -9/24). The constant part of N (gravity) is
integrated exactly (h phi_1(z) times it). Complex-conjugate modes are advanced once (the state is
real: y = sum_k 2 Re(V_k q_k), a real mode counts once).

History. The method needs N at the three previous steps. It is kept in a :class:`History` that
the caller owns (the engine, one per run) and that is valid only for the same system object, the
same step, a state equal to the one the last call ended on, and a speed and shaft angle that
continue from it. Otherwise (first block, a new system after a retune, a change of unbalance,
a divergence reset, a perturbed state) the run starts again: three steps of RK4 at a quarter
step (or finer) on the physical equations, N evaluated after each, then the Adams steps. A retune
during a speed ramp therefore restarts the history with the new system's modes; between two
retunes the gyroscopic change is the last term of N.

Extra forces. A force that depends on the state or is smooth in time enters like the unbalance:
a load vector (its generalised force, n) whose image Minv (...) in modal coordinates is one more
column of the input matrix ``P`` (:func:`modal_form` builds ``P`` from the list of input
vectors), and a value per step computed in :func:`_inputs`, integrated by the same 4th-order
formula. The external bearing force pair (bearing defects, ``force=`` of the rotor's
``integrate``: (fx, fy) front and rear, +f on the shaft's bearing rows, -f on the ring) is not
smooth: its rows are held over each sample (zero-order hold) and its pulses last a few samples,
so a cubic through its last four values would smear and shift them. Its four columns
``D = W_v Bd`` (:attr:`ModalForm.D`, ``Bd`` the system's map) are integrated exactly instead,
as gravity is, piece by piece: over a step of k output steps with rows f_0 .. f_(k-1),

    q(t + h) += a_(k-1),   a_j = e^(z / k) a_(j-1) + (h / k) phi_1(z / k) D f_j,   a_-1 = 0,

the dense output at theta = (j + 1) / k adding a_j (:meth:`ModalForm.force_args`,
:func:`exp_block`). The force is not part of N, so the history is the same with and without it
(a defect switched on or off needs no fresh start at the same step); the RK4 start-up steps add
``Bd f`` of their output step's row to their constant load, as ``kernels.rk4_block`` does with
a force. Without a force (None) numba compiles the kernel apart, its force branches pruned and
its force helpers no-ops: the unforced run bit for bit as before the input existed. (The rotor
runs a forced call on the short step: see ``FlexibleRotor.integrate``.)

Output. The block kernels write out only the state's coordinates asked for (``rows`` of
:func:`integrate`; the engine asks for the probe's position and velocity): per sample those rows
of Re(Y q), the same sums as the whole state's (bit for bit), the whole state where it is checked
(every ``kernels.CHECK`` steps) and at the end.

Step. The linear part is exact at any step; the explicit part is the contact's departure from
its tangent and the unbalance. :func:`step_allowed` checks a step against that part's largest
rate (the tangent contact stiffness at the rest through the ring masses), and the rotor falls
back to RK4 where the check refuses. :func:`dense_factor` chooses a longer internal step (2x,
at most 20 us) with the method's own dense output in between (the same cubic integrated to a
fraction of the step, :meth:`ModalForm.dense_args`) where its checks and a check run accept it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np
from numba.core import types
from numba.extending import overload

from ..clearance import table_force
from ..dynamics import FASTMATH, STATUS_OK, _hermite, _small_rotation
from . import kernels as kr

ORDER = 4                     # steps in the history (4th order)
BOOT_STEP = 2.5e-6            # the RK4 start-up steps are at most this long (s)
# how far apart (relative to the largest |lambda|) two conjugate eigenvalues may be counted
# as real, and the largest condition number of the scaled eigenvector matrix accepted
REAL_TOL = 1e-12
COND_LIMIT = 1e10
# Adams-Bashforth-like explicit part: its stability interval on the negative real axis is
# 0.3 / h for AB4; the contact's residual stiffness must stay inside it with this margin
EXPLICIT_MARGIN = 1.0
AB4_INTERVAL = 0.3


def _phi(z: np.ndarray, kmax: int = 4) -> np.ndarray:
    """phi_0 .. phi_kmax of complex ``z`` (kmax + 1, len(z)), accurate for small |z|."""
    z = np.asarray(z, dtype=complex)
    out = np.empty((kmax + 1, z.size), dtype=complex)
    small = np.abs(z) < 0.5
    # recursion phi_{k+1} = (phi_k - 1/k!) / z where |z| is not small
    zb = np.where(small, 1.0, z)
    out[0] = np.exp(z)
    for k in range(kmax):
        out[k + 1] = (out[k] - 1.0 / math.factorial(k)) / zb
    if small.any():
        zs = z[small]
        for k in range(kmax + 1):
            acc = np.zeros(zs.size, dtype=complex)
            term = np.ones(zs.size, dtype=complex) / math.factorial(k)
            for j in range(30):
                acc += term
                term = term * zs / (j + k + 1)
            out[k, small] = acc
    return out


def _lagrange() -> np.ndarray:
    """a[j, m]: the Lagrange polynomial of node -j on nodes 0, -1, -2, -3 as sum_m a_jm s^m."""
    nodes = -np.arange(ORDER, dtype=float)
    a = np.zeros((ORDER, ORDER))
    for j in range(ORDER):
        coef = np.array([1.0])
        for i in range(ORDER):
            if i != j:
                coef = np.convolve(coef, np.array([1.0, -nodes[i]]))[:] / (nodes[j] - nodes[i])
        # coef is highest power first (np.convolve of [1, -x_i]: s - x_i)
        a[j] = coef[::-1]
    return a


_A = _lagrange()


def adams_weights(z: np.ndarray, theta: float = 1.0) -> np.ndarray:
    """beta_j / h, j = 0..3 (4, len(z)), of the 4-step exponential Adams formula taken to
    t + theta h (theta 1: the step; 0 < theta < 1: its dense output, the same cubic in N
    integrated to theta h against e^(lambda (theta h - s)))."""
    ph = _phi(theta * np.asarray(z, dtype=complex), ORDER)
    fact = np.array([math.factorial(m) for m in range(ORDER)], dtype=float)
    tm = theta ** np.arange(1, ORDER + 1, dtype=float)          # theta^(m+1)
    return np.einsum('jm,m,m,mk->jk', _A, fact, tm, ph[1:ORDER + 1])


@dataclass(frozen=True)
class ModalForm:
    """The linear part of one system in modal coordinates, and the maps in and out of them."""

    lam: np.ndarray           # (m,) complex eigenvalues kept (one of each conjugate pair)
    Y: np.ndarray             # (2n, m) complex: y = Re(Y q) (weights 2 / 1 folded in)
    W: np.ndarray             # (m, 2n) complex: q = W y
    P: np.ndarray             # (m, n_in) complex: modal image of the inputs u
    pg: np.ndarray            # (m,) complex: modal image of gravity
    PG: np.ndarray            # (m, n) complex: modal image of -Minv G (per rad/s, on z')
    Kc: np.ndarray            # (4, 4) ring tangent stiffness at rest
    speed: float              # w_s of the linear part
    residual_rate: float      # 1/s: the explicit part's largest rate (see step_allowed)
    # (m, 4) complex: modal image of the external bearing force pair (``FlexSystem.Bd``), None
    # for a system without it
    D: np.ndarray | None = None
    _coef: dict = field(default_factory=dict, compare=False, repr=False)

    def kernel_args(self, dt: float) -> tuple:
        """The kernels' modal tuple for step ``dt`` (coefficients cached per step). Complex
        vectors of the m modes are stored as real rows [real parts | imaginary parts] (2m)."""
        c = self._coef.get(dt)
        if c is None:
            z = self.lam * dt
            E = np.exp(z)
            B = adams_weights(z) * dt                    # (4, m)
            cg = dt * _phi(z, 1)[1] * self.pg

            def split(a):                                # (..., m) complex -> (..., 2m) real
                return np.ascontiguousarray(np.concatenate([a.real, a.imag], axis=-1))

            c = (split(E), split(B), split(cg), split(self.P.T), split(self.PG.T),
                 np.ascontiguousarray(np.concatenate([self.Y.real, -self.Y.imag], axis=1)),
                 split(self.W.T), np.ascontiguousarray(self.Kc), float(self.speed),
                 split(self.lam), split(self.pg))
            c = c + (np.ascontiguousarray(c[MF_Y].T),)
            if len(self._coef) > 16:
                self._coef.clear()
            self._coef[dt] = c
        return c

    def output_args(self, dt: float, rows=None) -> tuple:
        """:meth:`kernel_args` and what the block kernels write out per sample: the columns
        ``rows`` of the state (None: all of it) as (their columns of Y^T (2m, k), their indices
        (k,)). Each is the same sum, in the same order, as the full state's (bit for bit)."""
        key = ('out', dt, None if rows is None else tuple(int(i) for i in rows))
        c = self._coef.get(key)
        if c is None:
            base = self.kernel_args(dt)
            YT = base[MF_YT]
            sel = np.arange(YT.shape[1], dtype=np.int64) if rows is None else \
                np.array(key[2], dtype=np.int64)
            if sel.size and not (sel.min() >= 0 and sel.max() < YT.shape[1]):
                raise ValueError(f'rows={key[2]!r}: state coordinates are 0 to '
                                 f'{YT.shape[1] - 1}')
            c = base + (YT if rows is None else np.ascontiguousarray(YT[:, sel]), sel)
            self._coef[key] = c
        return c

    def force_args(self, dt: float, k: int) -> tuple:
        """(e1, C) of the external force over a step ``dt`` made of ``k`` output steps, each
        with its own held force row f_j: its contribution to q is a_(k-1), a_j = e1 a_(j-1) +
        C f_j (a_-1 = 0), e1 = e^(z / k) (2m), C = (dt / k) phi_1(z / k) D (4, 2m): exact for
        a force constant over each output step (the zero-order hold of the rows)."""
        key = ('force', dt, k)
        c = self._coef.get(key)
        if c is None:
            if self.D is None:
                raise ValueError('this modal form has no external force input (its system has '
                                 'no Bd)')
            z = self.lam * dt / k
            e1 = np.exp(z)
            C = (dt / k) * _phi(z, 1)[1][:, None] * self.D           # (m, 4)
            c = (np.ascontiguousarray(np.concatenate([e1.real, e1.imag])),
                 np.ascontiguousarray(np.concatenate([C.real.T, C.imag.T], axis=1)))
            self._coef[key] = c
        return c

    def dense_args(self, dt: float, k: int) -> tuple:
        """(E, B, cg) of the dense outputs at theta = j / k, j = 1 .. k - 1, of a step ``dt``:
        (k - 1, 2m), (k - 1, 4, 2m), (k - 1, 2m); empty for k 1."""
        key = ('dense', dt, k)
        c = self._coef.get(key)
        if c is None:
            m = self.lam.size
            E = np.zeros((max(k - 1, 0), 2 * m))
            B = np.zeros((max(k - 1, 0), ORDER, 2 * m))
            cg = np.zeros((max(k - 1, 0), 2 * m))
            z = self.lam * dt
            for j in range(1, k):
                th = j / k
                e = np.exp(th * z)
                b = adams_weights(z, th) * dt
                g = th * dt * _phi(th * z, 1)[1] * self.pg
                E[j - 1] = np.concatenate([e.real, e.imag])
                B[j - 1] = np.concatenate([b.real, b.imag], axis=-1)
                cg[j - 1] = np.concatenate([g.real, g.imag])
            c = (E, B, cg)
            self._coef[key] = c
        return c


def modal_form(system, rest: np.ndarray) -> ModalForm:
    """Diagonalise the linear part of ``system`` about the rest state ``rest`` (see the module
    docstring). ValueError when the modes are not a usable basis (defective or ill-conditioned
    eigenvectors): the caller then integrates with RK4."""
    from .model import contact_tangent
    n = system.n
    r = n - 4
    z0 = np.asarray(rest, dtype=float)[:n]
    Kc = contact_tangent(system, z0)
    Minv = np.linalg.inv(system.M)
    Kt = system.K + Kc
    Ct = system.C + system.speed * system.G
    L = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ Kt, -Minv @ Ct]])
    # scale positions against velocities (|z'| ~ |lambda| |z|) for a well-conditioned basis
    s = float(np.sqrt(np.max(np.abs(np.linalg.eigvals(L)))))
    D = np.concatenate([np.full(n, 1.0 / s), np.full(n, s)])
    Ls = L * D[None, :] / D[:, None]       # D^-1 L D
    lam, Vs = np.linalg.eig(Ls)
    scale = np.max(np.abs(lam))
    cond = np.linalg.cond(Vs)
    if not np.isfinite(cond) or cond > COND_LIMIT:
        raise ValueError(f'the linearised flexible rotor has no well-conditioned modal basis '
                         f'(condition {cond:.3g} > {COND_LIMIT:g})')
    Ws = np.linalg.inv(Vs)
    V = D[:, None] * Vs                     # y = D ys
    W = Ws / D[None, :]
    real = np.abs(lam.imag) <= REAL_TOL * scale
    upper = lam.imag > REAL_TOL * scale
    if 2 * int(upper.sum()) + int(real.sum()) != 2 * n:
        raise ValueError("the linearised flexible rotor's eigenvalues do not pair up")
    keep = np.flatnonzero(real | upper)
    weight = np.where(real[keep], 1.0, 2.0)
    Vk = V[:, keep]
    if real.any():                          # real modes: real eigenvectors and rows
        Vk[:, real[keep]] = Vk[:, real[keep]].real
    Y = Vk * weight[None, :]
    Wk = W[keep]
    inputs = np.column_stack([system.Bb, system.Bu])          # (n, 6): ring forces, unbalance
    Wv = Wk[:, n:]
    P = Wv @ inputs
    pg = Wv @ system.bg
    AG = system.AG_T.T
    PG = -(Wv @ AG)
    Bd = getattr(system, 'Bd', None)
    D = None if Bd is None else np.ascontiguousarray(Wv @ Bd)
    # check: the kept modes rebuild the identity on real states
    err = np.max(np.abs((Y @ Wk).real - np.eye(2 * n)))
    if not err < 1e-6:
        raise ValueError(f'the modal basis of the flexible rotor does not invert ({err:.3g})')
    # the explicit part's rate: the contact departing from its tangent (at most the tangent
    # itself, the contact going slack or twice as stiff) through the ring masses
    mr = np.diag(system.M)[r:]
    rate = float(np.sqrt(np.max(np.abs(np.diag(Kc)[r:]) / mr)))
    return ModalForm(lam=lam[keep], Y=np.ascontiguousarray(Y), W=np.ascontiguousarray(Wk),
                     P=np.ascontiguousarray(P), pg=pg, PG=np.ascontiguousarray(PG),
                     Kc=np.ascontiguousarray(Kc[r:, r:]), speed=float(system.speed),
                     residual_rate=rate, D=D)


class History:
    """The multistep history of one run (owned by the caller; see the module docstring)."""

    def __init__(self):
        self.system = None
        self.dt = 0.0
        self.y_end = None
        self.phase = 0.0
        self.omega = 0.0
        self.N = self.q = None
        self.meta = np.zeros(2, dtype=np.int64)

    def clear(self) -> None:
        self.system = None

    def arrays_for(self, system, m: int, dt: float, y, phase0: float, omega: float) -> bool:
        """Make the arrays ready for a call; False (and a fresh start) if not a continuation."""
        if self.N is None or self.N.shape[1] != 2 * m:
            self.N = np.zeros((ORDER, 2 * m))
            self.q = np.zeros(2 * m)
            self.system = None
        d = (phase0 - self.phase + math.pi) % (2 * math.pi) - math.pi
        valid = (self.system is system and self.dt == dt and self.y_end is not None and
                 np.array_equal(self.y_end, y) and abs(d) <= 1e-7 and
                 abs(omega - self.omega) <= 1e-9 * max(abs(omega), 1.0))
        if not valid:
            self.meta[:] = 0
        return valid

    def record(self, system, dt, y, phase_end, omega_end, ok: bool) -> None:
        self.system = system if ok else None
        self.dt = dt
        self.y_end = y.copy()
        self.phase = phase_end
        self.omega = omega_end


# -- compiled ------------------------------------------------------------------------------

# The modal tuple ``mf`` of :meth:`ModalForm.kernel_args` (m modes, complex vectors as real rows
# [real parts | imaginary parts] of length 2m):
MF_E, MF_B, MF_CG, MF_P, MF_PG, MF_Y, MF_W, MF_KC, MF_SPEED, MF_LAM, MF_PGRAV, MF_YT = range(12)
# ... and for the block kernels (:meth:`ModalForm.output_args`) the coordinates written out per
# sample: their columns of MF_YT (2m, k) and their indices in the state (k,)
MF_YO, MF_ROWS = 12, 13


@numba.njit(cache=True, inline='always', error_model='numpy', fastmath=FASTMATH)
def _rows(q, Y, j0, j1, y):
    """y[j] = Re(Y q)_j for j in j0 .. j1 - 1 (``Y`` (2n, 2m): [Re Y | -Im Y])."""
    m2 = q.shape[0]
    for j in range(j0, j1):
        a = 0.0
        for k in range(m2):
            a += Y[j, k] * q[k]
        y[j] = a


@numba.njit(cache=True, inline='always', error_model='numpy', fastmath=FASTMATH)
def _state(q, YT, y):
    """y = Re(Y q), all of it (``YT`` (2m, 2n): [Re Y | -Im Y] transposed; column-wise)."""
    m2 = y.shape[0]
    for j in range(m2):
        y[j] = YT[0, j] * q[0]
    for k in range(1, q.shape[0]):
        qk = q[k]
        for j in range(m2):
            y[j] += YT[k, j] * qk


@numba.njit(cache=True, inline='always', error_model='numpy', fastmath=FASTMATH)
def _take(y, rows, o):
    """o[i] = y[rows[i]]: the coordinates written out of a physical state."""
    for i in range(rows.shape[0]):
        o[i] = y[rows[i]]


@numba.njit(cache=True, inline='always', error_model='numpy', fastmath=FASTMATH)
def _inputs(y, r, c, s, omega, alpha, p, tab_l, tab_r, Kc, u):
    """The input vector u at state ``y``, shaft angle (c, s), speed ``omega``: u[0:4] the ring
    forces F_bore + Kc z_ring (the contact minus its tangent), u[4:6] the unbalance. Further
    forces (see the module docstring) take further entries, with their columns in P."""
    z0 = y[r]
    z1 = y[r + 1]
    z2 = y[r + 2]
    z3 = y[r + 3]
    bxl, byl = table_force(z0, z1, 0.0, p[kr.I_CS2_L], p[kr.I_IHS_L], tab_l, 0.0, 0.0, Kc[0],
                           Kc[0], 0.0, False)
    bxr, byr = table_force(z2, z3, 0.0, p[kr.I_CS2_R], p[kr.I_IHS_R], tab_r, 0.0, 0.0, Kc[0],
                           Kc[0], 0.0, False)
    u[0] = bxl + Kc[0, 0] * z0 + Kc[0, 1] * z1 + Kc[0, 2] * z2 + Kc[0, 3] * z3
    u[1] = byl + Kc[1, 0] * z0 + Kc[1, 1] * z1 + Kc[1, 2] * z2 + Kc[1, 3] * z3
    u[2] = bxr + Kc[2, 0] * z0 + Kc[2, 1] * z1 + Kc[2, 2] * z2 + Kc[2, 3] * z3
    u[3] = byr + Kc[3, 0] * z0 + Kc[3, 1] * z1 + Kc[3, 2] * z2 + Kc[3, 3] * z3
    fu = p[kr.I_UNBALANCE]
    u[4] = fu * (omega * omega * c - alpha * s)
    u[5] = fu * (omega * omega * s + alpha * c)


@numba.njit(cache=True, inline='always', error_model='numpy', fastmath=FASTMATH)
def _nonlinear(y, n, c, s, omega, alpha, p, tab_l, tab_r, P, PG, Kc, ws, u, N, row):
    """N in modal coordinates at state ``y`` (its ring positions, and its velocities when
    ``omega`` differs from the system's speed ``ws``) into history row ``row``."""
    m2 = N.shape[1]
    _inputs(y, n - 4, c, s, omega, alpha, p, tab_l, tab_r, Kc, u)
    for k in range(m2):
        N[row, k] = P[0, k] * u[0]
    for i in range(1, u.shape[0]):
        ui = u[i]
        for k in range(m2):
            N[row, k] += P[i, k] * ui
    dw = omega - ws
    if dw != 0.0:
        for j in range(n):
            vj = dw * y[n + j]
            for k in range(m2):
                N[row, k] += PG[j, k] * vj


@numba.njit(cache=True, inline='always', error_model='numpy', fastmath=FASTMATH)
def _project(y, W, q):
    """q = W y (``W`` (2n, 2m): W transposed, split): the column-wise sum of :func:`_state`,
    from the physical state to the modal one."""
    _state(y, W, q)


@numba.njit(cache=True, inline='always')
def _history_rows(head):
    """The rows of N's history at the step's start (``head``) and one, two, three steps back."""
    return head, (head + 3) % 4, (head + 2) % 4, (head + 1) % 4


@numba.njit(cache=True, inline='always', error_model='numpy', fastmath=FASTMATH)
def _linear_part(q, E, cg, k, m):
    """(real, imaginary) of E_k q_k + cg_k, mode k of m: the linear part and gravity."""
    a = q[k]
    b = q[m + k]
    return E[k] * a - E[m + k] * b + cg[k], E[k] * b + E[m + k] * a + cg[m + k]


@numba.njit(cache=True, inline='always', error_model='numpy', fastmath=FASTMATH)
def _history_term(xr, xi, B, r, N, hh, k, m):
    """(xr, xi) plus B_r,k N_hh,k, mode k of m: one history row's term of the cubic."""
    nr = N[hh, k]
    ni = N[hh, m + k]
    return xr + (B[r, k] * nr - B[r, m + k] * ni), xi + (B[r, k] * ni + B[r, m + k] * nr)


@numba.njit(cache=True, inline='always', error_model='numpy', fastmath=FASTMATH)
def _adams(q, E, B, cg, N, head):
    """One exponential Adams step of q; history row ``head`` holds N at the step's start
    (the four rows' terms written out: the hot loop)."""
    m = q.shape[0] // 2
    h0, h1, h2, h3 = _history_rows(head)
    for k in range(m):
        xr, xi = _linear_part(q, E, cg, k, m)
        xr, xi = _history_term(xr, xi, B, 0, N, h0, k, m)
        xr, xi = _history_term(xr, xi, B, 1, N, h1, k, m)
        xr, xi = _history_term(xr, xi, B, 2, N, h2, k, m)
        xr, xi = _history_term(xr, xi, B, 3, N, h3, k, m)
        q[k] = xr
        q[m + k] = xi


@numba.njit(cache=True, error_model='numpy', fastmath=FASTMATH)
def _boot_step(y, t, dt, q, phase0, omega0, alpha, p, AT, g, AGT, bg, Bu, Bb, tab_l, tab_r,
               k1, k2, k3, k4, tmp, acc):
    """``q`` RK4 steps of dt / q from time ``t`` of the run (physical coordinates). Not
    inlined: the start-up only, and inlining the RK4 step would triple the kernels' compile
    time."""
    h = dt / q
    for i in range(q):
        t0 = t + i * h
        a0 = phase0 + omega0 * t0 + 0.5 * alpha * t0 * t0
        t1 = t0 + 0.5 * h
        a1 = phase0 + omega0 * t1 + 0.5 * alpha * t1 * t1
        t2 = t0 + h
        a2 = phase0 + omega0 * t2 + 0.5 * alpha * t2 * t2
        kr._step(y, math.cos(a0), math.sin(a0), math.cos(a1), math.sin(a1), math.cos(a2),
                 math.sin(a2), omega0 + alpha * t0, omega0 + alpha * t1, omega0 + alpha * t2,
                 alpha, g, h, p, AT, AGT, bg, Bu, Bb, tab_l, tab_r, k1, k2, k3, k4, tmp, acc)


@numba.njit(cache=True, inline='always', error_model='numpy', fastmath=FASTMATH)
def _dense(q, E, B, cg, N, head, j, qd):
    """The dense output theta = (j + 1) / k of the coming step into ``qd`` (as _adams)."""
    m = q.shape[0] // 2
    h1 = (head + 3) % 4
    h2 = (head + 2) % 4
    h3 = (head + 1) % 4
    for k in range(m):
        a = q[k]
        b = q[m + k]
        xr = E[j, k] * a - E[j, m + k] * b + cg[j, k]
        xi = E[j, k] * b + E[j, m + k] * a + cg[j, m + k]
        for r, hh in ((0, head), (1, h1), (2, h2), (3, h3)):
            nr = N[hh, k]
            ni = N[hh, m + k]
            xr += B[j, r, k] * nr - B[j, r, m + k] * ni
            xi += B[j, r, k] * ni + B[j, r, m + k] * nr
        qd[k] = xr
        qd[m + k] = xi


@numba.njit(cache=True, inline='always', error_model='numpy', fastmath=FASTMATH)
def _forced_parts(force, o0, kd, hold, e1, C, fa):
    """fa[j] (2m): the held force's exact contribution to q from the step's start to its
    output step j + 1 (``ModalForm.force_args``), for the step whose first output step is
    ``o0``."""
    m = fa.shape[1] // 2
    rows = force.shape[0]
    for j in range(kd):
        row = min((o0 + j) // hold, rows - 1)
        f0 = force[row, 0]
        f1 = force[row, 1]
        f2 = force[row, 2]
        f3 = force[row, 3]
        for k in range(m):
            ar = C[0, k] * f0 + C[1, k] * f1 + C[2, k] * f2 + C[3, k] * f3
            ai = C[0, m + k] * f0 + C[1, m + k] * f1 + C[2, m + k] * f2 + C[3, m + k] * f3
            if j > 0:
                pr = fa[j - 1, k]
                pi = fa[j - 1, m + k]
                ar += e1[k] * pr - e1[m + k] * pi
                ai += e1[k] * pi + e1[m + k] * pr
            fa[j, k] = ar
            fa[j, m + k] = ai


def _force_coefs(fargs):
    """(e1, C) of :meth:`ModalForm.force_args`; two empty arrays for None (by type)."""


def _force_parts(force, o0, kd, hold, e1, C, fa):
    """:func:`_forced_parts` when there is a force; nothing for None (chosen by type at compile
    time, see :func:`_ov_force_parts`)."""


def _add_force_part(x, fa, j, force):
    """x += fa[j] when there is a force; nothing for None (by type at compile time)."""


# The forced kernel's hot loop takes these by type, not behind ``if force is not None``:
# for a force array that test is constant but stays a branch in the compiled loop, which made
# the forced kernel 11 % slower than its separate copy was. Inlined in the caller (its
# fastmath flags): the same operations as the loops they replace.
@overload(_force_coefs, inline='always')
def _ov_force_coefs(fargs):
    if isinstance(fargs, types.NoneType):
        return lambda fargs: (np.empty(0), np.empty((4, 0)))
    return lambda fargs: fargs


@overload(_force_parts, inline='always')
def _ov_force_parts(force, o0, kd, hold, e1, C, fa):
    if isinstance(force, types.NoneType):
        return lambda force, o0, kd, hold, e1, C, fa: None
    return lambda force, o0, kd, hold, e1, C, fa: _forced_parts(force, o0, kd, hold, e1, C, fa)


@overload(_add_force_part, inline='always')
def _ov_add_force_part(x, fa, j, force):
    if isinstance(force, types.NoneType):
        return lambda x, fa, j, force: None

    def impl(x, fa, j, force):
        for k in range(x.shape[0]):
            x[k] += fa[j, k]
    return impl


@numba.njit(nogil=True, cache=True, error_model='numpy', fastmath=FASTMATH)
def exp_block(y, dt, nsteps, phase0, omega, alpha, p, AKCT, AGT, bg, Bu, Bb, tab_l, tab_r,
              out, stride, mf, N, q, meta, boot, dense, force=None, hold=1, Bf=None,
              fargs=None):
    """Advance ``y`` in place by ``nsteps`` exponential Adams steps (the contract of
    :func:`.kernels.rk4_block`). The history: ``N`` (4, 2m) the last four N, ``q`` (2m) the
    modal state, ``meta`` = (valid rows, row of the current step); with fewer than 4 valid rows
    the run starts with RK4 steps of dt / ``boot``. ``dense`` = (E, B, cg) of
    :meth:`ModalForm.dense_args`: with k - 1 rows, each step is k output steps long (``nsteps``
    and ``stride`` count output steps of dt / k; nsteps a multiple of k) and the states in
    between are the method's dense output. Returns (status, output steps done).

    ``force`` (rows, 4): the external bearing force pair, row r held over output steps
    [r * hold, (r + 1) * hold) (``..dynamics`` explains it; ``Bf`` the system's ``Bd``, (n, 4)).
    The start-up's RK4 steps add ``Bf f`` to their constant load, one output step at a time; an
    Adams step and its dense outputs add the force exactly (``fargs`` = (e1, C) of
    :meth:`ModalForm.force_args`, the force constant over each output step). The force is not
    part of N: the history (the contact's residual, unbalance, gyroscopic change) is the same as
    without it, a force switched on or off needs no fresh start. ``force`` None (``hold``,
    ``Bf``, ``fargs`` unused): numba compiles this kernel apart for it, its
    ``force is not None`` branches pruned and the force's parts in the hot loop no-ops
    (:func:`_force_parts`, :func:`_add_force_part`, chosen by type), the unforced run's
    arithmetic as it was before the input existed."""
    Ed, Bdn, cgd = dense
    kd = Ed.shape[0] + 1
    qd = np.empty(q.shape[0])
    E, B, cg, P, PG, Y, W, Kc, ws = (mf[MF_E], mf[MF_B], mf[MF_CG], mf[MF_P], mf[MF_PG],
                                     mf[MF_Y], mf[MF_W], mf[MF_KC], mf[MF_SPEED])
    YT = mf[MF_YT]
    YO = mf[MF_YO]                      # the columns of YT written out, and their rows
    sel = mf[MF_ROWS]
    m2 = y.shape[0]
    n = m2 // 2
    r = n - 4
    mq = q.shape[0]
    u = np.empty(P.shape[0])
    k1, k2, k3, k4, tmp, acc = kr._work(m2)
    fa = np.empty((kd, mq))             # the force's parts (:func:`_forced_parts`)
    e1, C = _force_coefs(fargs)
    load = bg                           # the RK4 steps' constant load
    if force is not None:
        rows = force.shape[0]
        load = bg.copy()                # bg + Bf f of the held row
    AT, g = kr._operator(AKCT, AGT, omega, alpha)
    good = y.copy()
    gyro = alpha != 0.0 or omega != ws
    head = meta[1]
    if meta[0] == 0:
        _project(y, W, q)
        _nonlinear(y, n, math.cos(phase0), math.sin(phase0), omega, alpha, p, tab_l, tab_r,
                   P, PG, Kc, ws, u, N, head)
        meta[0] = 1
    count = 0
    k_out = 0
    c0 = math.cos(phase0)
    s0 = math.sin(phase0)
    cf, sf = _small_rotation(omega * dt)
    booting = meta[0] < 4
    base = dt / kd                      # output step
    for i in range(nsteps // kd):
        t1 = (i + 1) * dt
        if booting:
            if force is not None or (kd > 1 and stride > 0):
                # start-up: RK4 output steps of ``base`` (each with its held force row), the
                # states between taken as they come
                for j in range(kd):
                    if force is not None:
                        kr._held(bg, Bf, force, min((i * kd + j) // hold, rows - 1), load)
                    _boot_step(y, i * dt + j * base, base, boot, phase0, omega, alpha, p, AT,
                               g, AGT, load, Bu, Bb, tab_l, tab_r, k1, k2, k3, k4, tmp, acc)
                    if j < kd - 1 and stride > 0:
                        count += 1
                        if count == stride:
                            _take(y, sel, out[k_out])
                            k_out += 1
                            count = 0
            else:
                _boot_step(y, i * dt, dt, boot * kd, phase0, omega, alpha, p, AT, g, AGT, bg,
                           Bu, Bb, tab_l, tab_r, k1, k2, k3, k4, tmp, acc)
            _project(y, W, q)
        else:
            _force_parts(force, i * kd, kd, hold, e1, C, fa)
            if kd > 1 and stride > 0:
                # the dense outputs inside this step (history row ``head`` is its start)
                for j in range(kd - 1):
                    count += 1
                    if count == stride:
                        _dense(q, Ed, Bdn, cgd, N, head, j, qd)
                        _add_force_part(qd, fa, j, force)
                        _state(qd, YO, out[k_out])
                        k_out += 1
                        count = 0
            _adams(q, E, B, cg, N, head)
            _add_force_part(q, fa, kd - 1, force)
            _rows(q, Y, r, r + 4, y)
            if gyro:
                _rows(q, Y, n, m2, y)
        # the shaft angle at the step's end
        if (i + 1) % kr.RESYNC == 0 or alpha != 0.0:
            ph = phase0 + omega * t1 + 0.5 * alpha * t1 * t1
            c0 = math.cos(ph)
            s0 = math.sin(ph)
        else:
            c_ = c0 * cf - s0 * sf
            s0 = s0 * cf + c0 * sf
            c0 = c_
        head = (head + 1) % 4
        _nonlinear(y, n, c0, s0, omega + alpha * t1, alpha, p, tab_l, tab_r, P, PG, Kc, ws, u,
                   N, head)
        if booting:
            meta[0] += 1
            booting = meta[0] < 4
        if stride > 0:
            count += 1
        done = (i + 1) * kd
        checking = done % kr.CHECK == 0 or done + kd > nsteps
        emit = stride > 0 and count == stride
        if checking and meta[0] >= 4:
            _state(q, YT, y)
        if checking:
            st = kr._status(y, p, n)
            if st != STATUS_OK:
                y[:] = good
                meta[0] = 0
                meta[1] = head
                return st, done
            good[:] = y
        if emit:
            if checking or meta[0] < 4:
                _take(y, sel, out[k_out])
            else:                           # only the coordinates written out
                _state(q, YO, out[k_out])
            k_out += 1
            count = 0
    meta[1] = head
    return STATUS_OK, (nsteps // kd) * kd


@numba.njit(nogil=True, cache=True, error_model='numpy', fastmath=FASTMATH)
def exp_poincare_run(y, dt, omega, phase0, n_rev, n_skip, p, AKCT, AGT, bg, Bu, Bb, tab_l,
                     tab_r, section, extrema, mf, boot):
    """:func:`.kernels.poincare_run` with the exponential Adams steps: ``n_rev`` revolutions
    at constant speed, the state at every revolution after ``n_skip`` into ``section`` (cubic
    Hermite between steps, the derivative lambda q + N in modal coordinates), each position's
    min / max into ``extrema`` (2, n), and when it has a third row the mean of each over the
    same samples (the motion is the same)."""
    E, B, cg, P, PG, Y, W, Kc, ws = (mf[MF_E], mf[MF_B], mf[MF_CG], mf[MF_P], mf[MF_PG],
                                     mf[MF_Y], mf[MF_W], mf[MF_KC], mf[MF_SPEED])
    lam = mf[MF_LAM]
    pgrav = mf[MF_PGRAV]
    m2 = y.shape[0]
    n = m2 // 2
    mm = E.shape[0]
    m = mm // 2
    N = np.zeros((4, mm))
    q = np.empty(mm)
    q_old = np.empty(mm)
    dq = np.empty(mm)
    u = np.empty(P.shape[0])
    k1, k2, k3, k4, tmp, acc = kr._work(m2)
    y_old = np.empty(m2)
    f_old = np.empty(m2)
    f_new = np.empty(m2)
    AT, g = kr._operator(AKCT, AGT, omega, 0.0)
    sm = kr._extrema_start(extrema, n)
    count = 0
    period = 2.0 * math.pi / omega
    total = int(math.ceil(n_rev * period / dt)) + 1
    cf, sf = _small_rotation(omega * dt)
    c0 = math.cos(phase0)
    s0 = math.sin(phase0)
    head = 0
    _project(y, W, q)
    _nonlinear(y, n, c0, s0, omega, 0.0, p, tab_l, tab_r, P, PG, Kc, ws, u, N, head)
    valid = 1
    rev = 0
    i = 0
    for i in range(total):
        t = i * dt
        t1 = t + dt
        y_old[:] = y
        q_old[:] = q
        h_old = head
        if valid < 4:
            _boot_step(y, t, dt, boot, phase0, omega, 0.0, p, AT, g, AGT, bg, Bu, Bb, tab_l,
                       tab_r, k1, k2, k3, k4, tmp, acc)
            _project(y, W, q)
        else:
            _adams(q, E, B, cg, N, head)
            _rows(q, Y, 0, m2, y)
        if (i + 1) % kr.RESYNC == 0:
            c0 = math.cos(phase0 + omega * t1)
            s0 = math.sin(phase0 + omega * t1)
        else:
            c_ = c0 * cf - s0 * sf
            s0 = s0 * cf + c0 * sf
            c0 = c_
        head = (head + 1) % 4
        _nonlinear(y, n, c0, s0, omega, 0.0, p, tab_l, tab_r, P, PG, Kc, ws, u, N, head)
        if valid < 4:
            valid += 1
        if (i + 1) % kr.CHECK == 0:
            st = kr._status(y, p, n)
            if st != STATUS_OK:
                return st, i + 1
        if rev >= n_skip:
            kr._extrema_add(extrema, sm, y, n)
            count += 1
        while rev < n_rev and (rev + 1) * period <= t1:
            if rev >= n_skip:
                # derivatives at both ends: y' = Re(Y (lambda q + N + gravity))
                for k in range(m):
                    dq[k] = lam[k] * q_old[k] - lam[m + k] * q_old[m + k] + N[h_old, k] \
                        + pgrav[k]
                    dq[m + k] = lam[k] * q_old[m + k] + lam[m + k] * q_old[k] \
                        + N[h_old, m + k] + pgrav[m + k]
                _rows(dq, Y, 0, m2, f_old)
                for k in range(m):
                    dq[k] = lam[k] * q[k] - lam[m + k] * q[m + k] + N[head, k] + pgrav[k]
                    dq[m + k] = lam[k] * q[m + k] + lam[m + k] * q[k] + N[head, m + k] \
                        + pgrav[m + k]
                _rows(dq, Y, 0, m2, f_new)
                _hermite(section[rev - n_skip], ((rev + 1) * period - t) / dt, dt, y_old,
                         f_old, y, f_new)
            rev += 1
        if rev >= n_rev:
            break
    kr._extrema_mean(extrema, sm, count, n)
    return kr._status(y, p, n), min(i + 1, total)


# -- Python side ---------------------------------------------------------------------------

def boot_substeps(dt: float) -> int:
    """RK4 steps per step of the start-up (at least 4, each at most BOOT_STEP)."""
    return max(4, int(math.ceil(dt / BOOT_STEP - 1e-9)))


def step_allowed(modal: ModalForm, dt: float) -> bool:
    """Whether the explicit part is stable at step ``dt``: the contact's residual rate (its
    tangent stiffness at rest through a ring mass, the most its departure from the tangent can
    reach with the ring leaving the contact or pressing twice as hard) inside the 4-step
    Adams-Bashforth interval with :data:`EXPLICIT_MARGIN`."""
    return modal.residual_rate * dt <= EXPLICIT_MARGIN * AB4_INTERVAL


DENSE = 2                     # the larger internal step: this many output steps
DENSE_MAX_STEP = 20e-6        # s: never longer (at 40 us the 20000 rpm orbit diverges)
DENSE_RATE = 0.45             # the contact's tangent rate times the long step at most
VERIFY_S = 0.02               # s of the check run from rest
VERIFY_TOL = 1e-5             # its RMS difference to the short step, of the orbit range


def dense_factor(system, modal: ModalForm, rest, dt: float) -> tuple[int, str]:
    """(k, why): the internal step k dt (k = DENSE) with dense output where it is safe at this
    operating point, else 1 (why names what refused it). Chosen from the eigenvalues (the
    step's unbalance phase and the step limit) and the contact's tangent stiffness (its rate
    times the step at most DENSE_RATE), then checked: VERIFY_S from rest with both steps, the
    shaft end's RMS difference at most VERIFY_TOL of its range. Cached per step on ``modal``."""
    key = ('dense-factor', dt)
    hit = modal._coef.get(key)
    if hit is not None:
        return hit
    h = DENSE * dt
    why = ''
    if h > DENSE_MAX_STEP * (1 + 1e-9):
        why = f'a step of {h:g} s is beyond {DENSE_MAX_STEP:g} s'
    elif modal.residual_rate * h > DENSE_RATE:
        why = (f'the contact tangent rate {modal.residual_rate:.3g} 1/s times {h:g} s is '
               f'beyond {DENSE_RATE:g}')
    elif modal.speed * h > 0.1:
        why = f'the shaft turns {modal.speed * h:.3g} rad per step (beyond 0.1)'
    else:
        n = int(round(VERIFY_S / h)) * DENSE
        runs = []
        for k in (1, DENSE):
            y = np.array(rest, dtype=float)
            o = np.empty((n, y.size))
            st, _ = integrate(y, dt, n, 0.0, modal.speed, 0.0, system, modal, o, 1, None, k)
            if st != STATUS_OK:
                why = f'the check run with the step {k * dt:g} s diverged'
                break
            runs.append(o[n // 2:, :2])
        if not why:
            rng = float(np.ptp(runs[0], axis=0).max())
            err = float(np.sqrt(np.mean((runs[1] - runs[0]) ** 2))) / max(rng, 1e-300)
            if not err <= VERIFY_TOL:
                why = (f'the check run with the step {h:g} s is {err:.2g} of the orbit off the '
                       f'{dt:g} s one (allowed {VERIFY_TOL:g})')
    out = (1, why) if why else (DENSE, '')
    modal._coef[key] = out
    return out


def integrate(y, dt, nsteps, phase0, omega, alpha, system, modal: ModalForm, out, stride,
              history: History | None = None, dense: int = 1, force=None, hold: int = 1,
              rows=None):
    """:func:`exp_block` on ``system`` with ``modal`` and ``history`` (a fresh start when None
    or not valid for this call); with ``dense`` k > 1 each step is k steps ``dt`` long, the
    states in between its dense output (``nsteps`` a multiple of k). ``force`` (rows, 4): the
    external bearing force pair, row r held over steps [r * hold, (r + 1) * hold) of ``dt``
    (:func:`exp_block` with it); None: the kernel without it, bit for bit as before the input.
    ``rows``: the state's coordinates written to ``out`` (N, len(rows)), the rest of the state
    made only where it is checked and at the end (None: all of it). (status, steps done)."""
    h = dt * dense
    mf = modal.output_args(h, rows)
    hist = History() if history is None else history
    hist.arrays_for(system, modal.lam.size, h, y, phase0, omega)
    if force is None:               # the kernel compiled without the force input
        extra = (None, 1, None, None)
    else:
        extra = (np.ascontiguousarray(force, dtype=float), max(1, int(hold)), system.Bd,
                 modal.force_args(h, dense))
    st, done = exp_block(y, h, nsteps, phase0, omega, alpha, *system.kernel_args, out, stride,
                         mf, hist.N, hist.q, hist.meta, boot_substeps(dt),
                         modal.dense_args(h, dense), *extra)
    T = nsteps * dt
    hist.record(system, h, y, phase0 + omega * T + 0.5 * alpha * T * T, omega + alpha * T,
                st == STATUS_OK)
    return st, done


def poincare(y, dt, omega, phase0, n_rev, n_skip, system, modal: ModalForm, section, extrema):
    """:func:`exp_poincare_run` on ``system`` with ``modal``."""
    return exp_poincare_run(y, dt, omega, phase0, n_rev, n_skip, *system.kernel_args, section,
                            extrema, modal.kernel_args(dt), boot_substeps(dt))


__all__ = ['ModalForm', 'History', 'modal_form', 'adams_weights', 'integrate', 'poincare',
           'step_allowed', 'boot_substeps', 'dense_factor', 'exp_block', 'exp_poincare_run']
