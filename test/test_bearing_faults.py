"""Bearing kinematics and defect forces against the textbook formulae (both bearings)."""

import json
import math

import numpy as np
import pytest

from spindle_sim.core import bearing_faults as bf
from spindle_sim.core.interference import inner_ring_state
from spindle_sim.core.params import RPM, UM, load_model, with_inputs

MODEL = load_model()


def textbook(dm, dw, z, alpha, fr):
    """Written out again from Harris & Kotzalas / Randall & Antoni, not from the module."""
    r = dw / dm * math.cos(alpha)
    return {'FTF': fr / 2 * (1 - r), 'BPFO': z * fr / 2 * (1 - r),
            'BPFI': z * fr / 2 * (1 + r), 'BSF': dm / (2 * dw) * fr * (1 - r * r)}


@pytest.mark.parametrize('side,name', [('left', '7009C'), ('right', '7008C')])
def test_textbook_both_bearings(side, name):
    b = MODEL.bearing(side)
    assert b.name == name
    for deg in (0.0, 15.0, 25.0, 40.0):
        a = math.radians(deg)
        got = bf.textbook_frequencies(b.pitch_d, b.ball_d, b.n_balls, a, 200.0)
        want = textbook(b.pitch_d, b.ball_d, b.n_balls, a, 200.0)
        for k in want:
            assert got[k] == pytest.approx(want[k], rel=1e-12)
        # one angle for both contacts: the model's kinematics are the textbook's
        o = bf.orders(b.pitch_d, b.ball_d, b.n_balls, a, a)
        for k in want:
            assert o[k] * 200.0 == pytest.approx(want[k], rel=1e-12)


def test_hand_numbers_7009C():
    """7009C at 15 deg (Z 16, Dw 9.525 mm, dm 60 mm): worked by hand."""
    b = MODEL.front
    f = bf.textbook_frequencies(b.pitch_d, b.ball_d, b.n_balls, math.radians(15.0), 1.0)
    assert f['FTF'] == pytest.approx(0.42333, abs=1e-5)
    assert f['BPFO'] == pytest.approx(6.7733, abs=1e-4)
    assert f['BPFI'] == pytest.approx(9.2267, abs=1e-4)
    assert f['BSF'] == pytest.approx(3.0756, abs=1e-4)


@pytest.mark.parametrize('side', ['left', 'right'])
def test_model_angles_from_jones(side):
    b = MODEL.bearing(side)
    # at rest both contact angles are the preload's: exactly the textbook at that angle
    k0 = bf.bearing_kinematics(MODEL, side, 0.0)
    assert k0.contact_angle_inner == pytest.approx(k0.contact_angle_outer, abs=1e-9)
    want = textbook(b.pitch_d, b.ball_d, b.n_balls, k0.contact_angle_outer, 1.0)
    for k in want:
        assert k0.orders[k] == pytest.approx(want[k], rel=1e-9)
    # at speed: Harris' outer raceway control with the Jones angles
    w = 12000 * RPM
    st = inner_ring_state(MODEL, side, 2 * UM, w)
    ai, ao = np.mean(st.contact_angle_inner), np.mean(st.contact_angle_outer)
    assert ai > ao                           # centrifugal force opens the inner angle
    k = bf.bearing_kinematics(MODEL, side, w)
    g = b.ball_d / b.pitch_d
    fr = 200.0
    ftf = fr * (1 - g * math.cos(ai)) / (1 + math.cos(ai - ao))
    assert k.frequencies['FTF'] == pytest.approx(ftf, rel=1e-12)
    assert k.frequencies['BPFO'] == pytest.approx(b.n_balls * ftf, rel=1e-12)
    assert k.frequencies['BPFI'] == pytest.approx(b.n_balls * (fr - ftf), rel=1e-12)
    assert k.frequencies['BSF'] == pytest.approx(ftf * (b.pitch_d + b.ball_d * math.cos(ao))
                                                 / b.ball_d, rel=1e-12)
    # and within ~1 % of the textbook at the nominal 15 deg
    nom = textbook(b.pitch_d, b.ball_d, b.n_balls, b.contact_angle, fr)
    for key in nom:
        assert k.frequencies[key] == pytest.approx(nom[key], rel=0.02)
    # a higher preload moves the angles and so the frequencies
    k2 = bf.bearing_kinematics(with_inputs(MODEL, preload_n=2000.0), side, w)
    assert k2.contact_angle_outer != pytest.approx(k.contact_angle_outer, abs=1e-4)


def test_cli_json(capsys):
    from spindle_sim.cli import main
    assert main(['bearing-frequencies', '--bearing', '7008C', '--speed-rpm', '9000',
                 '--preload-n', '600', '--json']) == 0
    out = json.loads(capsys.readouterr().out)
    k = bf.bearing_kinematics(with_inputs(MODEL, preload_n=600.0), 'right', 9000 * RPM)
    assert out['bearing'] == '7008C' and out['preload_n'] == 600.0
    for key in ('FTF', 'BPFO', 'BPFI', 'BSF'):
        assert out['frequencies_hz'][key] == pytest.approx(k.frequencies[key], rel=1e-12)
    assert main(['bearing-frequencies', '--bearing', '7007C', '--speed-rpm', '9000']) == 2
    assert '7009C' in capsys.readouterr().err


def test_load_loss():
    k_n = 1e10
    q = np.array([100.0, 100.0, 100.0])
    delta = (100.0 / k_n) ** (2 / 3)
    got = bf.load_loss(q, k_n, np.array([0.0, 0.5 * delta, 2 * delta]))
    assert got[0] == pytest.approx(0.0, abs=1e-9)
    assert got[1] == pytest.approx(100.0 * (1 - 0.5 ** 1.5))
    assert got[2] == pytest.approx(100.0)


@pytest.mark.parametrize('location,key', [('outer', 'BPFO'), ('inner', 'BPFI'),
                                          ('ball', 'BSF')])
def test_pulse_rate(location, key):
    """Pulses counted over 2 s at 12000 rpm come at the kinematic rate (ball: 2 BSF), slip
    included; the force is at most the ball's load."""
    fs, w = 100000.0, 12000 * RPM
    cache = bf.KinematicsCache(MODEL, 2 * UM)
    d = bf.make_defect(MODEL, '7009C', location, depth_um=5.0, width_mm=1.0, slip_percent=2.0)
    gen = bf.DefectForce(d, lambda s: cache('left', s))
    t = np.arange(1, int(2 * fs) + 1) / fs
    f = np.concatenate([gen.force(w * t[i:i + 7919], np.full(t[i:i + 7919].size, w))
                        for i in range(0, t.size, 7919)])
    mag = np.hypot(f[:, 0], f[:, 1])
    on = mag > 0
    starts = np.count_nonzero(on[1:] & ~on[:-1])
    kin = cache('left', w)
    rate = kin.frequencies[key] * (2 if location == 'ball' else 1)
    assert starts / 2.0 == pytest.approx(rate, rel=0.01)
    assert mag.max() <= kin.q_outer.max() * 1.0001 + kin.q_inner.max()
    assert mag.max() > 10.0
    # the same pulses when cut differently
    gen2 = bf.DefectForce(d, lambda s: cache('left', s))
    f2 = np.concatenate([gen2.force(w * t[i:i + 5000], np.full(t[i:i + 5000].size, w))
                         for i in range(0, t.size, 5000)])
    assert np.allclose(f2, f, rtol=0, atol=1e-7 * mag.max())  # cumsum rounding only


def test_defect_refused():
    with pytest.raises(ValueError, match='depth_um'):
        bf.make_defect(MODEL, '7009C', 'outer', depth_um=-1.0)
    with pytest.raises(ValueError, match='location'):
        bf.make_defect(MODEL, '7009C', 'race', depth_um=1.0)
    with pytest.raises(ValueError, match='slip_percent'):
        bf.make_defect(MODEL, 'rear', 'ball', depth_um=1.0, slip_percent=9)


def test_cage_fault_turns_with_the_cage():
    """A cage fault (one ball held short): a load deficit whose direction turns at FTF."""
    fs, w = 100000.0, 12000 * RPM
    cache = bf.KinematicsCache(MODEL, 2 * UM)
    d = bf.make_defect(MODEL, 'rear', 'cage', depth_um=2.0)
    f = bf.DefectForce(d, lambda s: cache('right', s)).force(
        w * np.arange(1, 100001) / fs, np.full(100000, w))
    mag = np.hypot(f[:, 0], f[:, 1])
    assert mag.min() > 0.0
    turns = np.unwrap(np.arctan2(f[:, 1], f[:, 0]))
    ftf = cache('right', w).frequencies['FTF']
    assert (turns[-1] - turns[0]) / (2 * math.pi) == pytest.approx(ftf, rel=1e-3)
    # the deficit is largest in the load zone (the bottom) where the ball carries most
    bottom = f[:, 1] < -0.9 * mag
    top = f[:, 1] > 0.9 * mag
    assert mag[bottom].mean() > mag[top].mean()
