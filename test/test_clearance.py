"""Outer-ring clearance fit: contact law, thermal clearance, Fig. 3 stiffness."""

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.special import gamma

from spindle_sim.core import clearance as cl
from spindle_sim.core.params import RPM, UM

N = 10.0 / 9.0


def direct_force(r, c, k, n=N):
    """Eq. (5) by brute-force quadrature, independent of the tabulated form."""
    if r <= c:
        return 0.0
    tm = math.acos(c / r)
    val = quad(lambda t: (r * math.cos(t) - c) ** n * math.cos(t), -tm, tm, epsabs=0,
               epsrel=1e-11, limit=400)[0]
    return k * val


@pytest.mark.parametrize('r_um,c_um', [(0.2, 0.0), (4.03, 4.0), (10.0003, 10.0), (3.0, 1.0),
                                       (1.0, 0.999999)])
def test_tabulated_contact_matches_quadrature(r_um, c_um):
    k, n, gc, hc, _, _ = (6.9e8, N) + cl.contact_tables(N) + (2, False)
    f, df = cl.radial_force(r_um * UM, c_um * UM, k, n, gc, hc)
    assert f == pytest.approx(direct_force(r_um * UM, c_um * UM, k), rel=1e-8)
    h = 1e-4 * (r_um - c_um) * UM
    fd = (direct_force(r_um * UM + h, c_um * UM, k) - direct_force(r_um * UM - h, c_um * UM, k))
    assert df == pytest.approx(fd / (2 * h), rel=1e-4)


def test_zero_clearance_closed_form():
    """C = 0: F = k r^n int cos^(n+1) = k r^n sqrt(pi) Gamma((n+2)/2) / Gamma((n+3)/2)."""
    gc, hc = cl.contact_tables(N)
    r, k = 0.15e-6, 7e8
    f, df = cl.radial_force(r, 0.0, k, N, gc, hc)
    closed = k * r ** N * math.sqrt(math.pi) * gamma((N + 2) / 2) / gamma((N + 3) / 2)
    assert f == pytest.approx(closed, rel=1e-10)
    assert df == pytest.approx(N * f / r, rel=1e-10)


def test_no_force_inside_clearance():
    gc, hc = cl.contact_tables(N)
    assert cl.radial_force(3.9e-6, 4e-6, 7e8, N, gc, hc) == (0.0, 0.0)
    assert cl.support_force(1e-6, -2e-6, 4e-6, 7e8, N, gc, hc, 2, False) == (0.0, 0.0)


def test_vector_force_points_back_and_scales_with_bearings():
    gc, hc = cl.contact_tables(N)
    x, y = 1.2e-6, -4.1e-6
    fx, fy = cl.support_force(x, y, 4e-6, 7e8, N, gc, hc, 2, False)
    f1, _ = cl.radial_force(math.hypot(x, y), 4e-6, 7e8, N, gc, hc)
    assert math.hypot(fx, fy) == pytest.approx(2 * f1, rel=1e-12)
    assert fx * x + fy * y < 0 and abs(fx * y - fy * x) < 1e-12 * abs(fx * x + fy * y)
    # paper's series reading: each ring takes the whole force at half the displacement
    sx, sy = cl.support_force(2 * x, 2 * y, 4e-6, 7e8, N, gc, hc, 2, True)
    assert math.hypot(sx, sy) == pytest.approx(f1, rel=1e-12)


def test_horizontal_stiffness_of_ring_in_bore_is_pendulum_like(model):
    """A ring pushed into its bore by W has horizontal stiffness ~ W / r (notes, point 2)."""
    k, n, gc, hc, nb, series = cl.contact_law(model)
    c = 4e-6
    w = model.support_load('left')
    r = cl.solve_displacement(w / nb, c, k, n, gc, hc)
    h = 1e-9
    fxp, _ = cl.support_force(h, -r, c, k, n, gc, hc, nb, series)
    fxm, _ = cl.support_force(-h, -r, c, k, n, gc, hc, nb, series)
    kx = -(fxp - fxm) / (2 * h)
    assert kx == pytest.approx(w / r, rel=1e-3)
    assert kx < 0.1 * nb * cl.radial_force(r, c, k, n, gc, hc)[1]


def test_fig3_values(model):
    """MODEL.md: 161.90 (paper 161.91, -0.006 %) and 64.87 kN/mm (k and T_p fitted to both);
    asserted to 0.01 %."""
    speed = 10000 * RPM
    assert cl.outer_ring_stiffness(model, 'left', 0.0, speed) == pytest.approx(161.91e6, rel=1e-4)
    assert cl.outer_ring_stiffness(model, 'left', 10 * UM, speed) == pytest.approx(64.87e6,
                                                                                   rel=1e-4)


def test_stiffness_falls_nonlinearly_with_clearance(model):
    speed = 10000 * RPM
    k = np.array([cl.outer_ring_stiffness(model, 'left', c * UM, speed) for c in range(0, 13)])
    assert np.all(np.diff(k) < 0)
    assert np.all(np.diff(k, 2) > 0)          # convex: the first micrometres matter most
    assert (k[0] - k[4]) > 2 * (k[4] - k[8])


@pytest.mark.parametrize('side', ['left', 'right'])
def test_stiffness_falls_with_speed_at_zero_clearance(model, side):
    k = [cl.outer_ring_stiffness(model, side, 0.0, n * RPM) for n in (0, 5000, 10000, 20000)]
    assert np.all(np.diff(k) < 0)


def test_zero_speed_has_no_thermal_change(model):
    assert cl.thermal_clearance_change(model, 'left', 0.0) == 0.0
    st = cl.outer_ring_state(model, 'left', 0.0, 0.0)
    assert st.clearance == 0.0 and st.penetration == st.displacement


def test_eq1_signs_bore_growth_opens_ring_growth_closes(model):
    t = model.temperatures
    hot_pedestal = replace(model, temperatures=replace(t, pedestal=t.pedestal + 5))
    hot_ring = replace(model, temperatures=replace(t, outer_ring=t.outer_ring + 5))
    base = cl.thermal_clearance_change(model, 'left', 10000 * RPM)
    assert cl.thermal_clearance_change(hot_pedestal, 'left', 10000 * RPM) > base
    assert cl.thermal_clearance_change(hot_ring, 'left', 10000 * RPM) < base


def test_closed_clearance_is_refused_with_reason(model):
    hot = replace(model, temperatures=replace(model.temperatures, outer_ring=40.0))
    with pytest.raises(ValueError, match='clearance_um=0 .*closes'):
        cl.outer_ring_stiffness(hot, 'left', 0.0, 10000 * RPM)
    with pytest.raises(ValueError, match='clearance=-1e-06 is outside the allowed range 0'):
        cl.outer_ring_stiffness(model, 'left', -1e-6, 0.0)


def test_bad_exponent_refused():
    with pytest.raises(ValueError, match='contact exponent'):
        cl.contact_tables(-1.0)
