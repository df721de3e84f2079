"""The flexible rotor's finite elements against analytic beams (no ROSS here)."""

import math

import numpy as np
import pytest

from spindle_sim.core.flexible import fe

E, NU, RHO = 210e9, 0.3, 7850.0


def _beam(L, d, n, di=0.0, **kw):
    m = fe.mesh([(0.0, L, d, di)], [], L / n, E, NU, RHO)
    return fe.assemble(m, (), **kw)


def _freqs(rotor, fixed=()):
    keep = np.setdiff1d(np.arange(rotor.n_dof), fixed)
    M, K = rotor.M[np.ix_(keep, keep)], rotor.K[np.ix_(keep, keep)]
    w2 = np.linalg.eigvalsh(np.linalg.solve(np.linalg.cholesky(M), np.linalg.solve(
        np.linalg.cholesky(M), K).T))
    f = np.sqrt(np.clip(np.sort(w2), 0, None)) / (2 * math.pi)
    return f[f > 1.0][::2]            # x and y planes repeat each frequency


def _timoshenko_pinned(L, d, di, n):
    """Exact n-th pinned-pinned frequency (Hz) of a uniform Timoshenko beam (lower branch)."""
    A = math.pi / 4 * (d * d - di * di)
    Ia = math.pi / 64 * (d ** 4 - di ** 4)
    kGA = fe.cowper_kappa(d, di, NU) * E / (2 * (1 + NU)) * A
    k = n * math.pi / L
    # (rho A w2 - kGA k^2)(rho Ia w2 - E Ia k^2 - kGA) - (kGA k)^2 = 0, quadratic in w2
    a = RHO * A * RHO * Ia
    b = -(RHO * A * (E * Ia * k * k + kGA) + kGA * k * k * RHO * Ia)
    c = kGA * k * k * (E * Ia * k * k + kGA) - (kGA * k) ** 2
    w2 = (-b - math.sqrt(b * b - 4 * a * c)) / (2 * a)
    return math.sqrt(w2) / (2 * math.pi)


def test_pinned_pinned_timoshenko_beam_matches_the_exact_frequencies():
    L, d, di = 0.3, 0.06, 0.02           # stubby: shear and rotary inertia matter (L/d = 5)
    rotor = _beam(L, d, 40, di)
    n = rotor.mesh.n_nodes
    fixed = [0 * 4 + fe.X, 0 * 4 + fe.Y, (n - 1) * 4 + fe.X, (n - 1) * 4 + fe.Y]
    f = _freqs(rotor, fixed)
    exact = [_timoshenko_pinned(L, d, di, k) for k in (1, 2, 3)]
    assert f[:3] == pytest.approx(exact, rel=1e-3)
    # and the Timoshenko effects are really in: Euler-Bernoulli is 4-20 % higher here
    A = math.pi / 4 * (d * d - di * di)
    Ia = math.pi / 64 * (d ** 4 - di ** 4)
    eb = [(k * math.pi / L) ** 2 * math.sqrt(E * Ia / (RHO * A)) / (2 * math.pi)
          for k in (1, 2, 3)]
    assert all(e > 1.03 * x for e, x in zip(eb, exact))


def test_free_free_slender_beam_matches_euler_bernoulli():
    L, d = 1.0, 0.01                     # L/d = 100: Timoshenko within 0.2 % of Euler-Bernoulli
    rotor = _beam(L, d, 40)
    f = _freqs(rotor)
    A, Ia = math.pi / 4 * d * d, math.pi / 64 * d ** 4
    c = math.sqrt(E * Ia / (RHO * A)) / (2 * math.pi * L * L)
    exact = [bl ** 2 * c for bl in (4.730041, 7.853205, 10.995608)]
    assert f[:3] == pytest.approx(exact, rel=2e-3)
    eb = _freqs(_beam(L, d, 40, shear=False, rotary=False))
    assert eb[:3] == pytest.approx(exact, rel=2e-4)


def test_mass_and_gravity_load_are_the_beams():
    rotor = _beam(0.3, 0.05, 10, 0.02)
    mass = RHO * math.pi / 4 * (0.05 ** 2 - 0.02 ** 2) * 0.3
    assert rotor.mass == pytest.approx(mass)
    f = rotor.gravity_load(9.81)
    assert np.sum(f[fe.Y::4]) == pytest.approx(-mass * 9.81)
    assert np.sum(np.abs(f[fe.X::4])) == 0.0


def test_forward_whirl_stiffens_and_backward_softens_with_speed():
    """An overhung disk on a cantilever: the gyroscopic split, its sign and skew symmetry."""
    m = fe.mesh([(0.0, 0.3, 0.03, 0.0)], [0.3], 0.03, E, NU, RHO)
    rotor = fe.assemble(m, [fe.Disk('d', m.n_nodes - 1, 2.0, 0.005, 0.01)])
    assert np.allclose(rotor.G, -rotor.G.T)
    keep = np.arange(4, rotor.n_dof)               # clamped at z = 0
    sub = np.ix_(keep, keep)
    f0 = fe.modes(rotor.M[sub], np.zeros_like(rotor.M[sub]), rotor.K[sub], 2)
    w = 20000 * 2 * math.pi / 60
    fw = fe.modes(rotor.M[sub], w * rotor.G[sub], rotor.K[sub], 2)
    assert f0.frequency_hz[0] == pytest.approx(f0.frequency_hz[1], rel=1e-9)
    assert fw.whirl('backward')[0] < f0.frequency_hz[0] < fw.whirl('forward')[0]
