"""Inner-ring interference fit: Hertz constants, Eqs. (12)-(14), Jones' model, Fig. 6 stiffness."""

import math
from dataclasses import replace

import numpy as np
import pytest

from spindle_sim.core import interference as it
from spindle_sim.core.params import RPM, UM

FIG6_10K = {2.0: 222.3e6, 20.0: 245.14e6}       # paper, 7009C, 10000 rpm, N/m


def cold(model):
    """The model without any temperature rise (centrifugal growth stays)."""
    t = model.temperatures
    return replace(model, temperatures=replace(t, pedestal=0.0, outer_ring=0.0, inner_ring=0.0,
                                               ball=0.0, shaft=0.0))


def k_um(model, di_um, rpm, side='left'):
    return it.inner_ring_stiffness(model, side, di_um * UM, rpm * RPM)


# --- Hertz --------------------------------------------------------------------------------------
def test_brewe_hamrock_constants_match_independent_figures(model):
    k_i, k_o = it.hertz_constants_brewe_hamrock(model.front, model.ring_material,
                                                model.ball_material)
    # MODEL.md: 2.866e10 / 2.573e10 against the notes' 2.87e10 / 2.57e10 (their 3 digits)
    assert k_i == pytest.approx(2.87e10, rel=0.002)
    assert k_o == pytest.approx(2.57e10, rel=0.002)


@pytest.mark.parametrize('side', ['left', 'right'])
def test_exact_hertz_agrees_with_brewe_hamrock(model, side):
    b = model.bearing(side)
    exact = it.hertz_constants(b, model.ring_material, model.ball_material)
    approx = it.hertz_constants_brewe_hamrock(b, model.ring_material, model.ball_material)
    # MODEL.md, 7009C: exact 2.824e10 / 2.575e10 against 2.866e10 / 2.573e10 (-1.5 %, +0.1 %)
    for e, a, tol in zip(exact, approx, (0.02, 0.002)):
        assert e == pytest.approx(a, rel=tol)
    assert exact[0] > exact[1]              # the inner contact (conformal less) is stiffer


def test_exact_hertz_tends_to_circular_contact(model):
    """Almost equal radii: K -> (4/3) E* sqrt(R) of a circular contact (E* = E'/2, R = R_x)."""
    ep = it._e_prime(model.ring_material, model.ball_material)
    rx, ry = 4e-3, 4e-3 * (1 + 1e-6)
    assert it._exact_k(rx, ry, ep) == pytest.approx(4 / 3 * ep / 2 * math.sqrt(rx), rel=1e-5)


# --- Eqs. (12)-(14) -----------------------------------------------------------------------------
def test_eq12_and_free_angle(model):
    b = model.front
    fd = it.fit_displacements(model, b, 10 * UM, 0.0)
    assert fd.u_f == pytest.approx(b.bore_d * 10 * UM / b.inner_groove_d, rel=1e-12)
    assert (fd.u_r, fd.u_c, fd.u_a) == (0.0, 0.0, 0.0)         # at rest: no rise, no spin
    assert it.free_contact_angle(model, b, 0.0, 0.0) == pytest.approx(b.contact_angle, abs=1e-12)
    # notes: "about 14.4 deg -> 9.9 deg" from 2 to 20 um; MODEL.md: 14.58 -> 10.05 deg
    a2 = math.degrees(it.free_contact_angle(model, b, 2 * UM, 0.0))
    a20 = math.degrees(it.free_contact_angle(model, b, 20 * UM, 0.0))
    assert a2 == pytest.approx(14.4, abs=0.2) and a20 == pytest.approx(9.9, abs=0.2)
    # at speed the thermal and centrifugal growths change the clearance of Eq. (13)
    fd = it.fit_displacements(model, b, 2 * UM, 10000 * RPM)
    bd = 2 * b.total_curvature * b.ball_d
    expect = math.acos(1 - (b.design_clearance - fd.u_f - fd.u_r - 2 * fd.u_c) / bd)
    assert it.free_contact_angle(model, b, 2 * UM, 10000 * RPM) == pytest.approx(expect,
                                                                                 rel=1e-9)


def test_zero_speed_state_is_the_static_eq14_solution(model):
    """No speed, no radial load: every ball at the Eq. (14) angle, Q = Fa / (Z sin a)."""
    s = it.inner_ring_state(model, 'left', 6 * UM, 0.0, radial_load=0.0)
    a = s.preload_contact_angle
    np.testing.assert_allclose(s.contact_angle_inner, a, atol=1e-10)
    np.testing.assert_allclose(s.contact_angle_outer, a, atol=1e-10)
    q = model.preload / (model.front.n_balls * math.sin(a))
    np.testing.assert_allclose(s.Q_inner, q, rtol=1e-9)
    np.testing.assert_allclose(s.Q_outer, q, rtol=1e-9)
    assert abs(s.radial_displacement) < 1e-15
    # Eq. (14) itself: Fa / (Z K_n (B Dw)^1.5) = sin a (cos a1 / cos a - 1)^1.5
    b = model.front
    k_i, k_o = it.hertz_constants(b, model.ring_material, model.ball_material)
    bd = b.total_curvature * b.ball_d
    lhs = model.preload / (b.n_balls * it.series_constant(k_i, k_o) * bd ** 1.5)
    rhs = math.sin(a) * (math.cos(s.free_contact_angle) / math.cos(a) - 1) ** 1.5
    assert lhs == pytest.approx(rhs, rel=1e-10)
    assert a > s.free_contact_angle                       # the preload opens the angle


@pytest.mark.parametrize('di_um', [0.0, 12.0])
def test_zero_speed_stiffness_closed_form(model, di_um):
    """Pure preload at rest: k_r = Z/2 [1.5 K_n dn^0.5 cos^2 a + Q sin^2 a / (B Dw + dn)]."""
    b = model.front
    s = it.inner_ring_state(model, 'left', di_um * UM, 0.0, radial_load=0.0)
    k_i, k_o = it.hertz_constants(b, model.ring_material, model.ball_material)
    k_n = it.series_constant(k_i, k_o)
    a = s.preload_contact_angle
    q = model.preload / (b.n_balls * math.sin(a))
    dn = (q / k_n) ** (2 / 3)
    bd = b.total_curvature * b.ball_d
    k = b.n_balls / 2 * (1.5 * k_n * dn ** 0.5 * math.cos(a) ** 2
                         + q * math.sin(a) ** 2 / (bd + dn))
    assert s.stiffness == pytest.approx(k, rel=1e-8)


# --- Jones' model at speed ----------------------------------------------------------------------
def _ball(model, rpm, di_um=10.0):
    b = it._bear(model.front, model.ring_material, model.ball_material, model.gyroscopic_moment)
    _, _, a1, a2 = it._geometry(model, model.front, di_um * UM, rpm * RPM)
    args = (np.array([a1]), np.array([a2]), np.array([rpm * RPM]))
    sol = it._solve(b, *args, model.preload, np.array([10.0]))
    return b, sol, args


def test_kinematics_roll_at_both_contacts_and_no_spin_at_outer(model):
    """Harris' outer-raceway-control speeds against the rolling conditions solved directly."""
    b, sol, args = _ball(model, 15000.0)
    *_, (qi, qo, si, ci, so, co) = it._equations(b, sol.x1, sol.x2, sol.da, sol.dr, *args)
    si, ci, so, co = si[0, 3], ci[0, 3], so[0, 3], co[0, 3]
    w, dw, dm = 15000 * RPM, b.dw, b.dm
    # unknowns: orbit w_m, ball's absolute angular velocity (axial, radial)
    mat = np.array([[0.0, so, co],                                    # no spin, outer contact
                    [dm / 2, dw / 2 * co, -dw / 2 * so],               # rolling, outer (fixed)
                    [dm / 2, -dw / 2 * ci, dw / 2 * si]])              # rolling, inner (turning)
    w_m, om_x, om_r = np.linalg.solve(mat, [0.0, 0.0, w * (dm / 2 - dw / 2 * ci)])
    wm_h, wr_h, sb = it._kinematics(si, ci, so, co, w, b.gam)
    assert wm_h == pytest.approx(w_m, rel=1e-12)
    cb = math.sqrt(1 - sb * sb)
    assert wr_h * cb == pytest.approx(om_x - w_m, rel=1e-10)       # spin relative to the cage
    assert abs(wr_h * sb) == pytest.approx(om_r, rel=1e-10)
    assert si > so                         # centrifugal force: inner angle opens, outer closes


def test_gyroscopic_friction_supplies_dh_dt(model):
    """The friction the equations apply at the outer contact gives the ball dH/dt = w_m x H.

    This fixes the sign convention of Eq. (16) independently of any book: with the opposite
    sign (|M_g| in Harris' form) the torque comes out reversed.
    """
    b, sol, args = _ball(replace(model, gyroscopic_moment='signed'), 15000.0)
    r1, r2, *_, (qi, qo, si, ci, so, co) = it._equations(b, sol.x1, sol.x2, sol.da, sol.dr,
                                                          *args)
    r1n, r2n, *_ = it._equations(replace(b, inertia=0.0), sol.x1, sol.x2, sol.da, sol.dr, *args)
    j = 5
    fx, fr = (r1 - r1n)[0, j], (r2 - r2n)[0, j]                # friction on the ball (x, r)
    so, co, si, ci = so[0, j], co[0, j], si[0, j], ci[0, j]
    torque = b.dw / 2 * (so * fr - co * fx)                    # (rho_o x F) . t, rho_o = Dw/2 n_o
    w = 15000 * RPM
    w_m, _, _ = it._kinematics(si, ci, so, co, w, b.gam)
    om_r = w_m * b.dm * so / b.dw          # radial spin: rolling and no spin at the outer contact
    assert torque > 0.0
    assert torque == pytest.approx(b.inertia * w_m * om_r, rel=1e-9)


def test_stiffness_matches_central_difference_of_the_solution(model):
    load, h = 10.84, 0.5                   # N: 0.5 N moves the ring ~2 nm, << contact ~2 um
    k = it.inner_ring_state(model, 'left', 10 * UM, 10000 * RPM, radial_load=load).stiffness
    up = it.inner_ring_state(model, 'left', 10 * UM, 10000 * RPM, radial_load=load + h)
    dn = it.inner_ring_state(model, 'left', 10 * UM, 10000 * RPM, radial_load=load - h)
    fd = 2 * h / (up.radial_displacement - dn.radial_displacement)
    assert k == pytest.approx(fd, rel=1e-5)


def test_axial_offset_ua_is_absorbed_by_the_force_controlled_preload(model):
    s0 = it.inner_ring_state(model, 'left', 10 * UM, 12000 * RPM)
    m2 = replace(model, shaft_length=2.5 * model.shaft_length, pedestal_length=0.05)
    s1 = it.inner_ring_state(m2, 'left', 10 * UM, 12000 * RPM)
    assert abs(s1.u_a - s0.u_a) > 5 * UM
    assert s1.stiffness == pytest.approx(s0.stiffness, rel=1e-9)
    np.testing.assert_allclose(s1.Q_inner, s0.Q_inner, rtol=1e-9)
    # the ring simply stops u_a earlier / later
    assert s1.axial_displacement - s0.axial_displacement == pytest.approx(-(s1.u_a - s0.u_a),
                                                                          rel=1e-6)


# --- Fig. 6 -------------------------------------------------------------------------------------
# MODEL.md: 249.8 (paper 245.14, +1.9 %) and 218.1 kN/mm (paper 222.3, -1.9 %): one temperature
# for both points, which it cannot meet both exactly; asserted to 2 %
def test_fig6_20um_point(model):
    assert k_um(model, 20.0, 10000) == pytest.approx(FIG6_10K[20.0], rel=0.02)


def test_fig6_2um_point(model):
    assert k_um(model, 2.0, 10000) == pytest.approx(FIG6_10K[2.0], rel=0.02)


def test_fig6_rises_with_interference_convex(model):
    di = np.arange(0.0, 20.01, 2.0) * UM
    for side in ('left', 'right'):
        k = it.inner_ring_stiffness_table(model, side, di, [10000 * RPM])[0]
        assert np.all(np.diff(k) > 0)
        assert np.all(np.diff(k, 2) > -1e-3 * k[0])           # convex (nearly straight)
        assert np.diff(k, 2).sum() > 0


def test_fig6_falls_with_speed(model):
    rpm = [0, 5000, 10000, 15000, 20000]
    k = np.array([k_um(model, 10.0, n) for n in rpm])
    assert np.all(np.diff(k) < 0)
    # notes' independent figures at 10 um: 240 / 235 / 210 / 166 at 0 / 10k / 15k / 20k rpm;
    # MODEL.md's table (heated): 238.9 / 231.5 / 205.4 / 161.5, at most -2.7 %
    np.testing.assert_allclose(k[[0, 2, 3, 4]], [240e6, 235e6, 210e6, 166e6], rtol=0.03)
    signed = replace(cold(model), gyroscopic_moment='signed')
    kc = np.array([k_um(signed, 10.0, n) for n in rpm])
    assert np.all(np.diff(kc) < 0)          # signed sense, no heat: monotonic as well


def test_notes_figures_are_the_magnitude_gyroscopic_sense_without_heat(model):
    """The notes' independent Jones figures come back with |M_g| in Harris' form, no heat."""
    m = replace(cold(model), gyroscopic_moment='magnitude')
    # MODEL.md: 221.5 / 235.1 / 253.8 (at most +0.12 %) and 238.9 at rest (-0.46 %)
    for di, ref in [(2, 221.5e6), (10, 235.0e6), (20, 253.5e6)]:
        assert k_um(m, di, 10000) == pytest.approx(ref, rel=0.002)
    assert k_um(m, 10, 0) == pytest.approx(240e6, rel=0.005)


# --- table, domain, errors ----------------------------------------------------------------------
def test_table_matches_single_calls_any_speed_order(model):
    di = np.array([0.0, 7.0, 30.0]) * UM
    speeds = np.array([20000.0, 0.0, 24000.0, 9000.0]) * RPM
    for side in ('left', 'right'):
        tab = it.inner_ring_stiffness_table(model, side, di, speeds)
        assert tab.shape == (4, 3)
        for i, w in enumerate(speeds):
            for j, d in enumerate(di):
                assert tab[i, j] == pytest.approx(it.inner_ring_stiffness(model, side, d, w),
                                                  rel=1e-7)


def test_whole_input_range_finite(model):
    """0-30 um x 0-24000 rpm (params.INPUT_RANGES), including closed operating clearance."""
    for side in ('left', 'right'):
        tab = it.inner_ring_stiffness_table(model, side, np.linspace(0, 30, 7) * UM,
                                            np.linspace(0, 24000, 9) * RPM)
        assert np.all(np.isfinite(tab)) and np.all(tab > 1e7)
    s = it.inner_ring_state(model, 'right', 30 * UM, 24000 * RPM)
    assert s.stiffness > 0 and np.all(np.isfinite(s.Q_inner))


def test_heavy_radial_load_unloads_balls_without_nan(model):
    s = it.inner_ring_state(model, 'left', 10 * UM, 10000 * RPM, radial_load=3000.0)
    assert np.all(np.isfinite(s.Q_inner)) and s.Q_inner.min() == 0.0
    assert np.isfinite(s.stiffness) and s.stiffness > 0


def test_interference_beyond_eq13_domain(model):
    lim = it.max_interference(model.front)
    assert lim / UM == pytest.approx(36.40, abs=0.01)
    with pytest.raises(ValueError, match=r'interference=.*0 to 36\.4 um'):
        it.inner_ring_state(model, 'left', 37 * UM, 0.0)
    with pytest.raises(ValueError, match='interference'):
        it.free_contact_angle(model, model.front, lim * (1 + 1e-9), 0.0)
    with pytest.raises(ValueError, match='interference'):
        it.inner_ring_stiffness_table(model, 'right', [10 * UM, 32 * UM], [0.0])


def test_free_angle_undefined_once_the_clearance_closes_at_speed(model):
    with pytest.raises(ValueError, match=r'interference=.*speed=.*allowed range at that speed'):
        it.free_contact_angle(model, model.rear, 30 * UM, 24000 * RPM)


@pytest.mark.parametrize('kwargs,name', [
    (dict(interference=-1e-6, speed=0.0), 'interference'),
    (dict(interference=float('nan'), speed=0.0), 'interference'),
    (dict(interference=5e-6, speed=-1.0), 'speed'),
    (dict(interference=5e-6, speed=float('inf')), 'speed'),
])
def test_bad_inputs_name_the_parameter(model, kwargs, name):
    with pytest.raises(ValueError, match=name):
        it.inner_ring_stiffness(model, 'left', **kwargs)
    with pytest.raises(ValueError, match=name):
        it.free_contact_angle(model, model.front, **kwargs)


def test_bad_side_and_load(model):
    with pytest.raises(ValueError, match='side'):
        it.inner_ring_stiffness(model, 'front', 0.0, 0.0)
    with pytest.raises(ValueError, match='radial_load'):
        it.inner_ring_state(model, 'left', 0.0, 0.0, radial_load=-5.0)


def test_newton_failure_is_a_value_error(model, monkeypatch):
    monkeypatch.setattr(it, '_MAX_ITER', 1)
    with pytest.raises(ValueError, match='Newton-Raphson.*did not converge.*7009C'):
        it.inner_ring_stiffness(model, 'left', 10 * UM, 10000 * RPM)
