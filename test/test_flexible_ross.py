"""The flexible rotor's FE model against ROSS (ross-rotordynamics 2.3.0, requirements-test.txt).

Every use of ROSS in the tests is in this module (the rotor is built by test/ross_spindle.py,
shared with bench/bench_ross_time.py): its import takes ~20 s (it needs plotly < 6). The same
shaft (the spindle geometry of config/flexible_rotor.yaml, element for element) and disks on
linear isotropic bearings at the four bearing stations: natural frequencies at 0 and 20000 rpm,
forward and backward, within 1 %; unbalance response at the probe (shaft end) within 2 %.
"""

import math
import warnings

import numpy as np
import pytest

from spindle_sim.core.flexible import fe
from spindle_sim.core.flexible.geometry import build_fe, load_geometry
from spindle_sim.core.params import load_model

import ross_spindle

with warnings.catch_warnings():
    warnings.simplefilter('ignore')
    rs = pytest.importorskip('ross')

K_BEARING, C_BEARING = ross_spindle.K_BEARING, ross_spindle.C_BEARING
RPM = 2 * math.pi / 60


@pytest.fixture(scope='module')
def pair():
    """(our rotor, our bearings, ROSS rotor): the same elements, disks and bearings."""
    model, geo = load_model(), load_geometry()
    ours = build_fe(geo, model)
    ross_rotor, nodes = ross_spindle.ross_rotor(rs, ours, geo, model)
    ours_b = [fe.LinearBearing(n, K_BEARING, C_BEARING) for n in nodes]
    return ours, ours_b, ross_rotor


def _ours_modes(ours, bearings, speed):
    Kb, Cb = fe.bearing_matrices(ours, bearings)
    return fe.modes(ours.M, Cb + speed * ours.G, ours.K + Kb, 12)


def _ross_modes(ross_rotor, speed):
    res = ross_rotor.run_modal(speed, num_modes=40)
    whirl = np.asarray(res.whirl_direction())
    f = res.wd / (2 * math.pi)
    lateral = whirl != 'None'                 # ROSS also has axial and torsional modes
    return f[lateral], whirl[lateral]


def test_natural_frequencies_at_standstill_match_ross(pair):
    ours, bearings, ross_rotor = pair
    mine = _ours_modes(ours, bearings, 0.0).frequency_hz[:8]
    theirs, _ = _ross_modes(ross_rotor, 0.0)
    assert mine == pytest.approx(np.sort(theirs)[:8], rel=0.01)


def test_forward_and_backward_whirl_at_20000_rpm_match_ross(pair):
    ours, bearings, ross_rotor = pair
    w = 20000 * RPM
    mine = _ours_modes(ours, bearings, w)
    theirs, whirl = _ross_modes(ross_rotor, w)
    n = 4
    fwd, bwd = np.sort(theirs[whirl == 'Forward']), np.sort(theirs[whirl == 'Backward'])
    assert mine.whirl('forward')[:n] == pytest.approx(fwd[:n], rel=0.01)
    assert mine.whirl('backward')[:n] == pytest.approx(bwd[:n], rel=0.01)
    # the gyroscopic split is really there (so the comparison above can fail on it)
    assert mine.whirl('forward')[1] > 1.01 * mine.whirl('backward')[1]


def test_unbalance_response_at_the_shaft_end_matches_ross(pair):
    ours, bearings, ross_rotor = pair
    geo = load_geometry()
    node = ours.mesh.node_at(geo.unbalance_planes[0][0])
    probe = ours.mesh.node_at(geo.stations['shaft_end'])
    me, phase = 20e-6, 0.3
    speeds = np.array([3000.0, 9000.0, 15000.0, 20000.0]) * RPM
    theirs = ross_rotor.run_unbalance_response(node, me, phase, speeds).forced_resp
    Kb, Cb = fe.bearing_matrices(ours, bearings)
    for j, w in enumerate(speeds):
        q = fe.frequency_response(ours.M, Cb + w * ours.G, ours.K + Kb,
                                  w * w * fe.unbalance_force(ours.n_dof, node, me, phase), w)
        for k in (fe.X, fe.Y):
            mine = q[4 * probe + k]
            ref = theirs[6 * probe + k, j]
            assert abs(mine) == pytest.approx(abs(ref), rel=0.02)
            assert abs(mine - ref) <= 0.02 * abs(ref)         # phase too
