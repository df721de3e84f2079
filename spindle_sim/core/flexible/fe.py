"""Finite-element rotor: Timoshenko shaft elements, rigid disks, linear bearings, modes.

Degrees of freedom per node, in this order: x, y (translations, m; y up, z along the shaft from
the probed shaft end) and theta_x, theta_y (rotations about x and y, rad, right-handed). With
small angles theta_y = dx/dz and theta_x = -dy/dz. The equations of motion of the free shaft are

    M q'' + Omega G q' + K q = f

with M the translational plus rotary inertia, G the gyroscopic matrix per unit spin speed
(skew-symmetric) and K the bending-plus-shear stiffness.

Element matrices: the uniform Timoshenko beam element of Friswell, Penny, Garvey and Lees,
*Dynamics of Rotating Machines* (Cambridge University Press, 2010), Sec. 5.4.5 (after Nelson,
"A finite rotating shaft element using Timoshenko beam theory", J. Mech. Des. 102, 1980):
with Phi = 12 E I / (kappa G A L^2),

    K  = E I / ((1 + Phi) L^3) [[12, 6L, -12, 6L], [6L, (4 + Phi) L^2, -6L, (2 - Phi) L^2], ...]
    M_t = rho A L / (840 (1 + Phi)^2) [[m1, m2 L, m3, -m4 L], ...]       (translational)
    M_r = rho I / (30 (1 + Phi)^2 L) [[36, m8 L, -36, m8 L], ...]        (rotary)
    G   = 2 M_r (rho I -> rho I_p = 2 rho I), coupling the two planes skew-symmetrically

written per plane in (w, dw/dz-like rotation) and mapped to the node DOFs above. The shear
coefficient kappa is Cowper's for a hollow circle (J. Appl. Mech. 33, 1966), the one ROSS uses by
default, so that the independent check against ROSS compares the same beam.

Rigid disk: m on x and y, I_d on theta_x and theta_y, and I_p Omega coupling theta_x, theta_y
(G[theta_x, theta_y] = I_p, G[theta_y, theta_x] = -I_p).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

NODE_DOF = 4
X, Y, TX, TY = range(NODE_DOF)


def cowper_kappa(outer_d: float, inner_d: float, nu: float) -> float:
    """Cowper's shear coefficient of a hollow circular section."""
    r2 = (inner_d / outer_d) ** 2
    r12 = (1.0 + r2) ** 2
    return 6.0 * r12 * (1.0 + nu) / (r12 * (7.0 + 6.0 * nu) + r2 * (20.0 + 12.0 * nu))


def _plane_matrices(L, A, Ia, E, G_s, rho, kappa, shear=True, rotary=True):
    """(K, M_t, M_r) of one plane, DOFs (w1, phi1, w2, phi2), phi the bending rotation that
    is dw/dz for a shear-rigid beam (Friswell et al. 2010, Sec. 5.4.5)."""
    phi = 12.0 * E * Ia / (kappa * G_s * A * L * L) if shear else 0.0
    k = E * Ia / ((1.0 + phi) * L ** 3)
    K = k * np.array([[12.0, 6 * L, -12.0, 6 * L],
                      [6 * L, (4 + phi) * L * L, -6 * L, (2 - phi) * L * L],
                      [-12.0, -6 * L, 12.0, -6 * L],
                      [6 * L, (2 - phi) * L * L, -6 * L, (4 + phi) * L * L]])
    m1 = 312 + 588 * phi + 280 * phi ** 2
    m2 = 44 + 77 * phi + 35 * phi ** 2
    m3 = 108 + 252 * phi + 140 * phi ** 2
    m4 = 26 + 63 * phi + 35 * phi ** 2
    m5 = 8 + 14 * phi + 7 * phi ** 2
    m6 = 6 + 14 * phi + 7 * phi ** 2
    Mt = rho * A * L / (840.0 * (1 + phi) ** 2) * np.array(
        [[m1, m2 * L, m3, -m4 * L],
         [m2 * L, m5 * L * L, m4 * L, -m6 * L * L],
         [m3, m4 * L, m1, -m2 * L],
         [-m4 * L, -m6 * L * L, -m2 * L, m5 * L * L]])
    m7 = 36.0
    m8 = 3 - 15 * phi
    m9 = 4 + 5 * phi + 10 * phi ** 2
    m10 = 1 + 5 * phi - 5 * phi ** 2
    Mr = rho * Ia / (30.0 * (1 + phi) ** 2 * L) * np.array(
        [[m7, m8 * L, -m7, m8 * L],
         [m8 * L, m9 * L * L, -m8 * L, -m10 * L * L],
         [-m7, -m8 * L, m7, -m8 * L],
         [m8 * L, -m10 * L * L, -m8 * L, m9 * L * L]])
    if not rotary:
        Mr = np.zeros((4, 4))
    return K, Mt, Mr


# element DOFs (x1, y1, tx1, ty1, x2, y2, tx2, ty2): the x-z plane is (x, theta_y), the y-z
# plane (y, -theta_x) in the plane matrices' (w, phi)
_XPLANE = (X, TY, NODE_DOF + X, NODE_DOF + TY)
_YPLANE = (Y, TX, NODE_DOF + Y, NODE_DOF + TX)
_YSIGN = np.array([1.0, -1.0, 1.0, -1.0])


def element_matrices(L: float, outer_d: float, inner_d: float, E: float, nu: float,
                     rho: float, shear: bool = True, rotary: bool = True,
                     gyroscopic: bool = True) -> tuple:
    """(M, G, K), 8 x 8, of a uniform hollow Timoshenko shaft element (G per rad/s)."""
    A = math.pi / 4 * (outer_d ** 2 - inner_d ** 2)
    Ia = math.pi / 64 * (outer_d ** 4 - inner_d ** 4)
    G_s = E / (2 * (1 + nu))
    Kp, Mt, Mr = _plane_matrices(L, A, Ia, E, G_s, rho, cowper_kappa(outer_d, inner_d, nu),
                                 shear, rotary)
    M = np.zeros((8, 8))
    K = np.zeros((8, 8))
    G = np.zeros((8, 8))
    xi, yi = np.array(_XPLANE), np.array(_YPLANE)
    S = np.outer(_YSIGN, _YSIGN)
    M[np.ix_(xi, xi)] += Mt + Mr
    M[np.ix_(yi, yi)] += (Mt + Mr) * S
    K[np.ix_(xi, xi)] += Kp
    K[np.ix_(yi, yi)] += Kp * S
    if gyroscopic:
        # slope coordinates a = dx/dz-plane, b = dy/dz-plane: G[a, b] = +2 M_r, G[b, a] = -2 M_r
        # (a disk's I_d a'' + I_p Omega b' = Q_a); b-plane DOFs carry the sign of _YSIGN
        Gp = 2.0 * Mr
        G[np.ix_(xi, yi)] += Gp * _YSIGN[None, :]
        G[np.ix_(yi, xi)] -= Gp * _YSIGN[:, None]
    return M, G, K


@dataclass(frozen=True)
class Disk:
    """A rigid disk at a node: mass (kg), diametral and polar inertia (kg m^2)."""

    name: str
    node: int
    mass: float
    Id: float
    Ip: float


@dataclass(frozen=True)
class LinearBearing:
    """An isotropic linear bearing from a node to ground: k (N/m), c (N s/m)."""

    node: int
    k: float
    c: float = 0.0


@dataclass(frozen=True)
class ShaftMesh:
    """Nodes (z, m) and elements (outer_d, inner_d per element) of a stepped shaft."""

    z: np.ndarray
    outer_d: np.ndarray
    inner_d: np.ndarray
    E: float
    nu: float
    rho: float

    @property
    def n_nodes(self) -> int:
        return len(self.z)

    @property
    def n_dof(self) -> int:
        return NODE_DOF * len(self.z)

    def node_at(self, z: float) -> int:
        i = int(np.argmin(np.abs(self.z - z)))
        if abs(self.z[i] - z) > 1e-9:
            raise ValueError(f'no node at z = {z:g} m (the mesh puts one at every station)')
        return i

    @property
    def mass(self) -> float:
        L = np.diff(self.z)
        return float(self.rho * np.sum(math.pi / 4 * (self.outer_d ** 2 - self.inner_d ** 2) * L))


def mesh(sections, points, max_length: float, E: float, nu: float, rho: float) -> ShaftMesh:
    """Mesh sections [(z0, z1, outer_d, inner_d), ...] with a node at every section end and at
    every z in ``points``, no element longer than ``max_length``."""
    sections = sorted((tuple(map(float, s)) for s in sections), key=lambda s: s[0])
    for a, b in zip(sections, sections[1:]):
        if abs(a[1] - b[0]) > 1e-12:
            raise ValueError(f'shaft sections must be contiguous: {a[1]} != {b[0]}')
    z0, z1 = sections[0][0], sections[-1][1]
    breaks = {round(s[0], 12) for s in sections} | {round(z1, 12)}
    for p in points:
        if not z0 <= p <= z1:
            raise ValueError(f'station z = {p:g} m is off the shaft ({z0:g} to {z1:g} m)')
        breaks.add(round(float(p), 12))
    breaks = sorted(breaks)
    z = [breaks[0]]
    for a, b in zip(breaks, breaks[1:]):
        n = max(1, math.ceil((b - a) / max_length - 1e-9))
        z.extend(np.linspace(a, b, n + 1)[1:])
    z = np.array(z)
    mid = 0.5 * (z[1:] + z[:-1])
    od = np.empty(len(mid))
    idd = np.empty(len(mid))
    for s in sections:
        sel = (mid >= s[0]) & (mid <= s[1])
        od[sel], idd[sel] = s[2], s[3]
    return ShaftMesh(z=z, outer_d=od, inner_d=idd, E=E, nu=nu, rho=rho)


@dataclass(frozen=True)
class RotorFE:
    """Assembled free rotor (shaft + disks), full FE matrices (G per rad/s)."""

    mesh: ShaftMesh
    disks: tuple
    M: np.ndarray
    G: np.ndarray
    K: np.ndarray
    meta: dict = field(default_factory=dict)

    @property
    def n_dof(self) -> int:
        return self.M.shape[0]

    def dof(self, node: int, which: int) -> int:
        return NODE_DOF * node + which

    @property
    def mass(self) -> float:
        return self.mesh.mass + sum(d.mass for d in self.disks)

    def gravity_load(self, g: float) -> np.ndarray:
        """Nodal force vector of gravity (-y) on shaft and disks, consistent with M."""
        ones = np.zeros(self.n_dof)
        ones[Y::NODE_DOF] = 1.0
        return -g * (self.M @ ones)


def assemble(mesh_: ShaftMesh, disks=(), shear=True, rotary=True, gyroscopic=True) -> RotorFE:
    n = mesh_.n_dof
    M = np.zeros((n, n))
    G = np.zeros((n, n))
    K = np.zeros((n, n))
    for e in range(mesh_.n_nodes - 1):
        L = mesh_.z[e + 1] - mesh_.z[e]
        Me, Ge, Ke = element_matrices(L, mesh_.outer_d[e], mesh_.inner_d[e], mesh_.E, mesh_.nu,
                                      mesh_.rho, shear, rotary, gyroscopic)
        s = slice(NODE_DOF * e, NODE_DOF * (e + 2))
        M[s, s] += Me
        G[s, s] += Ge
        K[s, s] += Ke
    for d in disks:
        b = NODE_DOF * d.node
        M[b + X, b + X] += d.mass
        M[b + Y, b + Y] += d.mass
        M[b + TX, b + TX] += d.Id
        M[b + TY, b + TY] += d.Id
        if gyroscopic:
            G[b + TX, b + TY] += d.Ip
            G[b + TY, b + TX] -= d.Ip
    return RotorFE(mesh=mesh_, disks=tuple(disks), M=M, G=G, K=K)


def bearing_matrices(rotor: RotorFE, bearings) -> tuple[np.ndarray, np.ndarray]:
    """(K_b, C_b) of linear isotropic bearings to ground, full size."""
    Kb = np.zeros_like(rotor.K)
    Cb = np.zeros_like(rotor.K)
    for b in bearings:
        for w in (X, Y):
            i = rotor.dof(b.node, w)
            Kb[i, i] += b.k
            Cb[i, i] += b.c
    return Kb, Cb


# --- modes ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Modes:
    """Damped modes of M q'' + C q' + K q = 0, sorted by frequency (positive imaginary parts)."""

    frequency_hz: np.ndarray      # damped natural frequencies
    damping_ratio: np.ndarray
    forward: np.ndarray           # bool: forward whirl (with the spin)
    shapes: np.ndarray            # (n_dof, modes) complex displacement shapes

    def whirl(self, direction: str) -> np.ndarray:
        sel = self.forward if direction == 'forward' else ~self.forward
        return self.frequency_hz[sel]


def whirl_forward(shapes: np.ndarray, node_dof: int = NODE_DOF, xs=None, ys=None) -> np.ndarray:
    """True where a complex mode shape (n, modes) whirls forward: the forward-circular part
    |X + iY| of its orbits outweighs the backward one |X - iY| (summed over the nodes)."""
    xs = np.arange(X, shapes.shape[0], node_dof) if xs is None else np.asarray(xs)
    ys = np.arange(Y, shapes.shape[0], node_dof) if ys is None else np.asarray(ys)
    Xc, Yc = shapes[xs], shapes[ys]
    fwd = np.sum(np.abs(Xc + 1j * Yc) ** 2, axis=0)
    bwd = np.sum(np.abs(Xc - 1j * Yc) ** 2, axis=0)
    return fwd > bwd


def modes(M, C, K, n: int | None = None, xs=None, ys=None, node_dof: int = NODE_DOF) -> Modes:
    """Damped modes (state-space eigenproblem), lowest ``n`` by frequency; rigid-body (zero)
    modes and overdamped roots are left out."""
    nd = M.shape[0]
    Minv = np.linalg.inv(M)
    A = np.block([[np.zeros((nd, nd)), np.eye(nd)], [-Minv @ K, -Minv @ C]])
    lam, vec = np.linalg.eig(A)
    scale = np.max(np.abs(lam)) + 1.0
    sel = lam.imag > 1e-9 * scale
    lam, vec = lam[sel], vec[:nd, sel]
    order = np.argsort(lam.imag)
    lam, vec = lam[order], vec[:, order]
    if n is not None:
        lam, vec = lam[:n], vec[:, :n]
    wn = np.abs(lam)
    return Modes(frequency_hz=lam.imag / (2 * math.pi), damping_ratio=-lam.real / wn,
                 forward=whirl_forward(vec, node_dof, xs, ys), shapes=vec)


def frequency_response(M, C, K, force: np.ndarray, omega: float) -> np.ndarray:
    """Complex amplitude q of M q'' + C q' + K q = Re(force e^{i omega t})."""
    return np.linalg.solve(K - omega ** 2 * M + 1j * omega * C, force)


def unbalance_force(n_dof: int, node: int, magnitude: float, phase: float) -> np.ndarray:
    """Complex amplitude, per omega^2, of an unbalance m e at ``node`` with angle ``phase``:
    f = m e omega^2 (cos(omega t + phase), sin(omega t + phase))."""
    f = np.zeros(n_dof, dtype=complex)
    f[NODE_DOF * node + X] = magnitude * np.exp(1j * phase)
    f[NODE_DOF * node + Y] = magnitude * np.exp(1j * phase) * (-1j)
    return f


__all__ = ['element_matrices', 'cowper_kappa', 'Disk', 'LinearBearing', 'ShaftMesh', 'mesh',
           'RotorFE', 'assemble', 'bearing_matrices', 'Modes', 'modes', 'whirl_forward',
           'frequency_response', 'unbalance_force', 'NODE_DOF', 'X', 'Y', 'TX', 'TY']
