"""Bearing kinematics, defect frequencies and localized-defect forces (SI, no I/O).

Characteristic frequencies
--------------------------
The textbook formulae (one contact angle alpha, outer ring stationary, pure rolling; Harris &
Kotzalas, Rolling Bearing Analysis; Randall & Antoni, Rolling element bearing diagnostics) with
``g = (Dw / dm) cos alpha`` and ``f_r`` the shaft frequency::

    FTF  = f_r / 2 (1 - g)                  cage (fundamental train)
    BPFO = Z FTF = Z f_r / 2 (1 - g)        ball pass, outer race
    BPFI = Z (f_r - FTF) = Z f_r / 2 (1 + g)
    BSF  = dm / (2 Dw) f_r (1 - g^2)        ball spin (roll) frequency relative to the cage

The model's own frequencies use the contact angles Jones' model computes at the operating point
(:func:`.interference.inner_ring_state`: preload, speed, fit, temperatures): under centrifugal
force the inner contact angle a_i grows and the outer one a_o falls. The cage speed is Harris'
outer-raceway-control orbit speed, the one the Jones model itself uses
(:func:`.interference._kinematics`)::

    w_m / w = (1 - (Dw/dm) cos a_i) / (1 + cos(a_i - a_o))

BPFO = Z w_m / 2 pi, BPFI = Z (w - w_m) / 2 pi, and BSF the ball's roll rate over the outer
race contact, ``w_m (dm + Dw cos a_o) / Dw`` (pure rolling at the controlling race). With
a_i = a_o all four reduce to the textbook formulae exactly (a test checks it).

Defect forces
-------------
A localized defect of depth ``h`` and width ``w`` lets the rolling element that passes it drop
into it: the ball's elastic approach delta = (Q / K_n)^(2/3) (K_n the series inner/outer Hertz
constant) shrinks by the drop ``h(u) = h_max sin(pi u / w)`` (u: where the contact is inside
the defect, ``h_max = min(h, w^2 / (4 Dw))``: a ball cannot reach the bottom of a narrow
defect), so its load falls by ``dQ = Q - K_n max(delta - h(u), 0)^1.5``. The bearing then pushes
the shaft by ``dQ cos a`` less along the ball's radius: a force pair ``+dQ cos a e_r`` on the
shaft at the bearing, ``-dQ cos a e_r`` on the outer ring (the engine integrates it with every
other force, :meth:`.rotor.RotorModel.integrate` ``force=``). Q is the ball load the Jones
solution gives at the defect's angle from the static load direction (gravity: the load zone is
at the bottom), so a rotating defect is load-modulated:

=========  =================================================================================
outer      fixed at ``angle`` on the outer race; a pulse every ball pass (BPFO), constant load
inner      on the inner race, turning with the shaft; pulses at BPFI, modulated at 1X
ball       on one ball: it meets the outer and the inner race once each per roll revolution
           (2 BSF), the load follows the ball round the cage (FTF)
cage       cage fault: one ball held short (e.g. a worn pocket or an undersized ball) by
           ``depth`` all the time: a load deficit going round with the cage, at FTF
=========  =================================================================================

Slip: real bearings do not roll exactly; the intervals between passes scatter by a few per
cent (Randall & Antoni). Pass k happens at the nominal pass phase ``k + D_k`` with D an AR(1)
sequence (coefficient 0.9) whose increments have the standard deviation ``slip``: the mean
frequency stays the kinematic one, the pulses are not exactly periodic (the envelope spectrum's
higher harmonics smear, as measured ones do). Seeded: the same defect gives the same pulses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .interference import _bear, inner_ring_state
from .params import RPM, UM, SpindleModel, check_range

LOCATIONS = ('outer', 'inner', 'ball', 'cage')
LOAD_ANGLE = -0.5 * math.pi        # static load direction (gravity, y up): the load zone
SLIP_AR = 0.9                      # AR(1) coefficient of the pass-phase scatter
SPEED_BUCKET_RPM = 100.0           # kinematics (contact angles, ball loads) cached per bucket
SIDE_OF = {'front': 'left', 'rear': 'right', 'left': 'left', 'right': 'right'}


def textbook_frequencies(pitch_d: float, ball_d: float, n_balls: int, contact_angle: float,
                         shaft_hz: float) -> dict:
    """FTF, BPFO, BPFI, BSF (Hz) of the textbook formulae (module docstring), one angle."""
    g = ball_d / pitch_d * math.cos(contact_angle)
    ftf = 0.5 * shaft_hz * (1.0 - g)
    return {'FTF': ftf, 'BPFO': n_balls * ftf, 'BPFI': 0.5 * n_balls * shaft_hz * (1.0 + g),
            'BSF': pitch_d / (2.0 * ball_d) * shaft_hz * (1.0 - g * g)}


def orders(pitch_d: float, ball_d: float, n_balls: int, alpha_i: float, alpha_o: float) -> dict:
    """The four frequencies per shaft revolution (orders) with inner / outer contact angles
    (Harris' outer raceway control, module docstring)."""
    gam = ball_d / pitch_d
    ci, co = math.cos(alpha_i), math.cos(alpha_o)
    cage = (1.0 - gam * ci) / (1.0 + math.cos(alpha_i - alpha_o))
    return {'FTF': cage, 'BPFO': n_balls * cage, 'BPFI': n_balls * (1.0 - cage),
            'BSF': cage * (1.0 + gam * co) / gam}


@dataclass(frozen=True)
class BearingKinematics:
    """One bearing at an operating point: contact angles, orders and frequencies, ball loads."""

    bearing: str
    side: str                       # 'left' (front) or 'right' (rear)
    speed: float                    # rad/s
    contact_angle_inner: float      # rad, mean over the balls (Jones)
    contact_angle_outer: float
    orders: dict                    # FTF, BPFO, BPFI, BSF per shaft revolution
    frequencies: dict               # Hz
    q_inner: np.ndarray             # N per ball, ball j at 2 pi j / Z from the load direction
    q_outer: np.ndarray
    k_n: float                      # series Hertz constant, N / m^1.5
    n_balls: int
    ball_d: float
    pitch_d: float


def bearing_kinematics(model: SpindleModel, side: str, speed: float,
                       interference: float = 2 * UM) -> BearingKinematics:
    """Kinematics of one bearing of ``side`` ('left'/'front' or 'right'/'rear') at ``speed``
    (rad/s) and ``interference`` (m), the preload and temperatures of ``model``."""
    if side not in SIDE_OF:
        raise ValueError(f'side={side!r}: allowed front (left) or rear (right)')
    side = SIDE_OF[side]
    b = model.bearing(side)
    st = inner_ring_state(model, side, interference, speed)
    ai = float(np.mean(st.contact_angle_inner))
    ao = float(np.mean(st.contact_angle_outer))
    o = orders(b.pitch_d, b.ball_d, b.n_balls, ai, ao)
    fr = speed / (2.0 * math.pi)
    jb = _bear(b, model.ring_material, model.ball_material, model.gyroscopic_moment)
    return BearingKinematics(
        bearing=b.name, side=side, speed=float(speed), contact_angle_inner=ai,
        contact_angle_outer=ao, orders=o, frequencies={k: v * fr for k, v in o.items()},
        q_inner=np.array(st.Q_inner, dtype=float), q_outer=np.array(st.Q_outer, dtype=float),
        k_n=jb.k_n, n_balls=b.n_balls, ball_d=b.ball_d, pitch_d=b.pitch_d)


def side_of_bearing(model: SpindleModel, name: str) -> str:
    """'left' or 'right' for a bearing name of the model (7009C, 7008C) or front / rear."""
    if name in SIDE_OF:
        return SIDE_OF[name]
    for side in ('left', 'right'):
        if model.bearing(side).name == name:
            return side
    raise ValueError(f'bearing={name!r}: allowed {model.front.name} (front), '
                     f'{model.rear.name} (rear), front, rear')


def model_frequencies(model: SpindleModel, speed: float, interference: float = 2 * UM) -> list:
    """Kinematics of both bearings (front, rear) at ``speed``."""
    return [bearing_kinematics(model, side, speed, interference) for side in ('left', 'right')]


# --- defects -----------------------------------------------------------------------------------
DEFECT_RANGES = {                   # name -> (low, high, unit)
    'depth_um': (0.0, 500.0, 'um'),
    'width_mm': (0.01, 10.0, 'mm'),
    'angle_deg': (-360.0, 360.0, 'deg'),
    'slip_percent': (0.0, 5.0, '%'),
    'seed': (0, 2 ** 31 - 1, ''),
}


@dataclass(frozen=True)
class Defect:
    """A localized bearing defect (SI). ``side`` 'left' (front) / 'right' (rear)."""

    side: str
    location: str                   # outer | inner | ball | cage
    depth: float                    # m
    width: float                    # m, along the race (cage: unused)
    angle: float = LOAD_ANGLE       # rad, outer: place on the race; inner: at shaft angle 0
    slip: float = 0.01              # std of the pass-interval scatter, fraction
    seed: int = 0

    def __post_init__(self):
        if self.side not in ('left', 'right'):
            raise ValueError(f"side={self.side!r}: allowed 'left' (front) or 'right' (rear)")
        if self.location not in LOCATIONS:
            raise ValueError(f'location={self.location!r}: allowed {", ".join(LOCATIONS)}')


def make_defect(model: SpindleModel, bearing: str, location: str, depth_um: float,
                width_mm: float = 1.0, angle_deg: float | None = None,
                slip_percent: float = 1.0, seed: int = 0) -> Defect:
    """A :class:`Defect` from edge units, every value checked by ``check_range``."""
    side = side_of_bearing(model, bearing)
    if location not in LOCATIONS:
        raise ValueError(f'location={location!r}: allowed {", ".join(LOCATIONS)}')
    vals = dict(depth_um=depth_um, width_mm=width_mm, slip_percent=slip_percent, seed=seed)
    if angle_deg is not None:
        vals['angle_deg'] = angle_deg
    for k, v in vals.items():
        check_range(k, v, *DEFECT_RANGES[k])
    if int(seed) != seed:
        raise ValueError(f'seed={seed!r} must be a whole number')
    return Defect(side=side, location=location, depth=depth_um * UM, width=width_mm * 1e-3,
                  angle=LOAD_ANGLE if angle_deg is None else math.radians(angle_deg),
                  slip=slip_percent / 100.0, seed=int(seed))


def _periodic(q: np.ndarray, psi: np.ndarray) -> np.ndarray:
    """Ball load at angles ``psi`` from the load direction, linear between the Z balls."""
    z = q.size
    x = np.mod(psi, 2 * math.pi) * (z / (2 * math.pi))
    i = np.floor(x).astype(np.int64) % z
    f = x - np.floor(x)
    return q[i] * (1.0 - f) + q[(i + 1) % z] * f


def load_loss(q: np.ndarray, k_n: float, drop: np.ndarray) -> np.ndarray:
    """dQ = Q - K_n max(delta - h, 0)^1.5 with delta = (Q / K_n)^(2/3) (module docstring)."""
    delta = np.cbrt(np.maximum(q, 0.0) / k_n) ** 2
    return q - k_n * np.maximum(delta - drop, 0.0) ** 1.5


class DefectForce:
    """The force pair of one defect, sample by sample, from the shaft's angle and speed.

    :meth:`force` takes the absolute shaft angle (rad, continuous) and speed (rad/s) of each
    sample and returns (N, 2): the force on the shaft at the bearing (x, y), N; the outer ring
    takes its opposite. Its state (cage and roll angles, slip sequence) carries on from call to
    call, so the pulses do not depend on how a run is cut into chunks.
    """

    def __init__(self, defect: Defect, kinematics):
        """``kinematics(speed) -> BearingKinematics`` of the defect's bearing (cached by the
        caller per speed bucket)."""
        self.defect = defect
        self.kin = kinematics
        self._prev = None               # shaft angle of the last sample
        self.cage = 0.0                 # cage angle (ball 0), rad
        self.roll = 0.0                 # ball 0's roll angle relative to the cage, rad
        self._rng = np.random.default_rng(defect.seed)
        self._d = np.zeros(0)           # slip offsets D_k for k in [_k0, _k0 + len)
        self._k0 = 0
        self._last_d = 0.0

    # pass phase with slip: pass k at nominal phase k + D_k
    def _offsets(self, k_lo: int, k_hi: int) -> np.ndarray:
        while self._k0 + self._d.size <= k_hi:
            xi = np.clip(self._rng.standard_normal(4096), -3.0, 3.0) * self.defect.slip
            d = np.empty(4096)
            last = self._last_d
            for j in range(4096):
                last = SLIP_AR * last + xi[j]
                d[j] = last
            self._last_d = last
            keep = max(0, min(self._d.size, k_lo - self._k0))
            self._d = np.concatenate([self._d[keep:], d])
            self._k0 += keep
        return self._d[k_lo - self._k0:k_hi - self._k0 + 1]

    def _within(self, phase: np.ndarray) -> np.ndarray:
        """Fraction (0-1) through the current pass of each sample's nominal pass phase."""
        if self.defect.slip == 0.0:
            return phase - np.floor(phase)
        k_lo = int(math.floor(phase.min())) - 3
        k_hi = int(math.floor(phase.max())) + 4
        k_lo = max(k_lo, self._k0)
        ks = np.arange(k_lo, k_hi + 1)
        p = ks + self._offsets(k_lo, k_hi)
        i = np.clip(np.searchsorted(p, phase, side='right') - 1, 0, p.size - 2)
        return np.clip((phase - p[i]) / (p[i + 1] - p[i]), 0.0, 1.0 - 1e-12)

    def force(self, shaft_angle: np.ndarray, speed: np.ndarray) -> np.ndarray:
        d = self.defect
        n = shaft_angle.size
        out = np.zeros((n, 2))
        if n == 0:
            return out
        prev = shaft_angle[0] if self._prev is None else self._prev
        dth = np.diff(shaft_angle, prepend=prev)
        self._prev = float(shaft_angle[-1])
        kin = self.kin(float(np.mean(speed)))
        o = kin.orders
        cage = self.cage + np.cumsum(dth * o['FTF'])
        roll = self.roll + np.cumsum(dth * o['BSF'])
        self.cage = float(cage[-1])
        self.roll = float(roll[-1])
        z = kin.n_balls
        h_max = min(d.depth, d.width ** 2 / (4.0 * kin.ball_d))
        if d.location == 'cage':
            psi = cage - LOAD_ANGLE
            theta = cage
            q = _periodic(kin.q_outer, psi)
            dq = load_loss(q, kin.k_n, np.full(n, d.depth)) * math.cos(kin.contact_angle_outer)
        else:
            if d.location == 'outer':
                phase = z * (cage - d.angle) / (2 * math.pi)
                arc = 2 * math.pi * 0.5 * (kin.pitch_d + kin.ball_d *
                                           math.cos(kin.contact_angle_outer)) / z
                theta = np.full(n, d.angle)
                q = _periodic(kin.q_outer, theta - LOAD_ANGLE)
                ca = np.full(n, math.cos(kin.contact_angle_outer))
            elif d.location == 'inner':
                theta = shaft_angle + d.angle
                phase = z * (theta - cage) / (2 * math.pi)
                arc = 2 * math.pi * 0.5 * (kin.pitch_d - kin.ball_d *
                                           math.cos(kin.contact_angle_inner)) / z
                q = _periodic(kin.q_inner, theta - LOAD_ANGLE)
                ca = np.full(n, math.cos(kin.contact_angle_inner))
            else:                                   # ball: outer race on even, inner on odd
                phase = 2.0 * roll / (2 * math.pi)
                arc = 0.5 * math.pi * kin.ball_d
                theta = cage
                even = (np.floor(phase).astype(np.int64) % 2) == 0
                psi = cage - LOAD_ANGLE
                q = np.where(even, _periodic(kin.q_outer, psi), _periodic(kin.q_inner, psi))
                ca = np.where(even, math.cos(kin.contact_angle_outer),
                              math.cos(kin.contact_angle_inner))
            u = self._within(phase) * arc
            inside = u < d.width
            drop = np.where(inside, h_max * np.sin(math.pi * np.minimum(u, d.width) / d.width),
                            0.0)
            dq = np.where(inside, load_loss(q, kin.k_n, drop), 0.0) * ca
        out[:, 0] = dq * np.cos(theta)
        out[:, 1] = dq * np.sin(theta)
        return out


class KinematicsCache:
    """``bearing_kinematics`` per side and speed bucket (SPEED_BUCKET_RPM) for one model and
    interference: what a :class:`DefectForce` calls for every chunk of samples."""

    def __init__(self, model: SpindleModel, interference: float):
        self.model = model
        self.interference = interference
        self._cache = {}

    def __call__(self, side: str, speed: float) -> BearingKinematics:
        bucket = max(1, int(round(abs(speed) / RPM / SPEED_BUCKET_RPM)))
        key = (side, bucket)
        k = self._cache.get(key)
        if k is None:
            k = self._cache[key] = bearing_kinematics(
                self.model, side, bucket * SPEED_BUCKET_RPM * RPM, self.interference)
        return k


__all__ = ['LOCATIONS', 'LOAD_ANGLE', 'textbook_frequencies', 'orders', 'BearingKinematics',
           'bearing_kinematics', 'model_frequencies', 'side_of_bearing', 'Defect',
           'make_defect', 'DEFECT_RANGES', 'DefectForce', 'KinematicsCache', 'load_loss']
