"""The same linear rotor through ROSS's ``run_time_response`` and through ours, as a ratio.

The spindle's shaft and disks (config/flexible_rotor.yaml, element for element, as in
test/test_flexible_ross.py) on linear isotropic bearings at the four bearing stations (5e7 N/m,
300 N s/m per row), driven by the default unbalance (20 g mm at the motor rotor) at 10000 rpm,
from rest, 0.1 s, output at 100 kHz (the vibrometer's rate), no gravity.

- ROSS 2.3.0: ``Rotor.run_time_response(speed, F, t)`` on its full FE model (6 DOF per node),
  default method.
- Ours: the flexible model's reduction (the free shaft's modes below 2 x cutoff_hz, bearings
  included, plus the static correction of the unbalance load) integrated by the flexible model's
  compiled RK4 kernel (``kernels.rk4_block``) at 1e-5 s, every step kept (100 kHz).

Prints both wall times (ours with and without building the reduced model), the ratio, and how far
apart the two responses at the shaft end are (RMS of the difference over RMS of ROSS's, over the
last half). Needs requirements-test.txt (ross-rotordynamics, plotly < 6); its import (~20 s) is
not timed.

    .venv/bin/python bench/bench_ross_time.py [--duration-s 0.1]
"""

import argparse
import math
import sys
import time
import warnings
from pathlib import Path

import numpy as np
from scipy.linalg import eigh

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / 'test'))
from ross_spindle import C_BEARING, K_BEARING, ross_rotor  # noqa: E402
from spindle_sim.core.flexible import fe, kernels as kr  # noqa: E402
from spindle_sim.core.flexible.geometry import build_fe, load_geometry  # noqa: E402
from spindle_sim.core.flexible.model import RETAIN_FACTOR  # noqa: E402
from spindle_sim.core.params import load_model  # noqa: E402

DT = 1e-5


def reduced(ours, nodes, geo, node_u, me):
    """Kernel arguments of the linear rotor reduced as the flexible model reduces its shaft."""
    Kb, Cb = fe.bearing_matrices(ours, [fe.LinearBearing(n, K_BEARING, C_BEARING)
                                        for n in nodes])
    M, K, C, G = ours.M, ours.K + Kb, Cb, ours.G
    w2, Phi = eigh(K, M)
    keep = np.sqrt(np.clip(w2, 0, None)) / (2 * math.pi) < RETAIN_FACTOR * geo.cutoff_hz
    Phi = Phi[:, keep]
    U = np.zeros((ours.n_dof, 2))
    U[ours.dof(node_u, fe.X), 0] = 1.0
    U[ours.dof(node_u, fe.Y), 1] = 1.0
    X = np.linalg.solve(K, U)
    X -= Phi @ (Phi.T @ (M @ X))                     # static correction, M-orthogonal
    X /= np.sqrt(np.einsum('ij,ij->j', X, M @ X))
    T = np.column_stack([Phi, X])
    Mr, Kr, Cr, Gr = (T.T @ A @ T for A in (M, K, C, G))
    Minv = np.linalg.inv(Mr)
    n = T.shape[1]
    p = np.zeros(len(kr.P_NAMES))
    p[kr.I_UNBALANCE] = me
    p[kr.I_CS2_L] = p[kr.I_CS2_R] = 1e30             # no bore contact: a linear rotor
    p[kr.I_IHS_L] = p[kr.I_IHS_R] = 1.0
    p[kr.I_SMAX_L] = p[kr.I_SMAX_R] = 1e300
    tab = np.zeros((2, 4))
    args = (p, np.ascontiguousarray((Minv @ np.hstack([Kr, Cr])).T),
            np.ascontiguousarray((Minv @ Gr).T), np.zeros(n),
            np.ascontiguousarray(Minv @ T.T @ U), np.zeros((n, 4)), tab, tab)
    return T, args


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--duration-s', type=float, default=0.1, help='simulated time (0.1)')
    ap.add_argument('--speed-rpm', type=float, default=10000.0, help='speed (10000)')
    a = ap.parse_args(argv)
    model, geo = load_model(), load_geometry()
    ours = build_fe(geo, model)
    node_u = ours.mesh.node_at(geo.unbalance_planes[0][0])
    probe = ours.mesh.node_at(geo.stations['shaft_end'])
    me, phase = model.unbalance, 0.3
    w = a.speed_rpm * 2 * math.pi / 60
    steps = int(round(a.duration_s / DT))
    t = np.arange(steps + 1) * DT
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        t0 = time.perf_counter()
        import ross as rs
        rotor, nodes = ross_rotor(rs, ours, geo, model, K_BEARING, C_BEARING)
        t_import = time.perf_counter() - t0
        F = np.zeros((len(t), rotor.ndof))
        F[:, rotor.number_dof * node_u + 0] = me * w * w * np.cos(w * t + phase)
        F[:, rotor.number_dof * node_u + 1] = me * w * w * np.sin(w * t + phase)
        t0 = time.perf_counter()
        res = rotor.run_time_response(w, F, t)
        t_ross = time.perf_counter() - t0
    theirs = np.asarray(res.yout)[:, [rotor.number_dof * probe, rotor.number_dof * probe + 1]]

    T, args = reduced(ours, nodes, geo, node_u, me)          # compile / load the kernel first
    y = np.zeros(2 * T.shape[1])
    kr.rk4_block(y, DT, 10, phase, w, 0.0, *args, np.empty((10, y.size)), 1)
    t0 = time.perf_counter()
    T, args = reduced(ours, nodes, geo, node_u, me)
    t_build = time.perf_counter() - t0
    y = np.zeros(2 * T.shape[1])
    out = np.empty((steps, y.size))
    t0 = time.perf_counter()
    status, _ = kr.rk4_block(y, DT, steps, phase, w, 0.0, *args, out, 1)
    t_ours = time.perf_counter() - t0
    assert status == 0, status
    rows = T[[ours.dof(probe, fe.X), ours.dof(probe, fe.Y)]]
    mine = np.vstack([np.zeros(2), out[:, :T.shape[1]] @ rows.T])
    half = slice(len(t) // 2, None)
    diff = np.sqrt(np.mean((mine[half] - theirs[half]) ** 2)) / np.sqrt(
        np.mean(theirs[half] ** 2))
    print(f'linear spindle rotor, {a.speed_rpm:g} rpm, {a.duration_s:g} s from rest, output '
          f'at 100 kHz ({len(t)} samples); ROSS full model {rotor.ndof} DOF, ours '
          f'{T.shape[1]} reduced coordinates')
    print(f'  ROSS run_time_response   {t_ross:8.3f} s   (building the ROSS rotor: '
          f'{t_import:.2f} s, not counted)')
    print(f'  ours, RK4 kernel          {t_ours:8.3f} s   (+ {t_build:.3f} s building the '
          f'reduced model)')
    print(f'  ROSS / ours               {t_ross / t_ours:8.1f} x   (with our build: '
          f'{t_ross / (t_ours + t_build):.1f} x)')
    print(f'  shaft-end response, RMS difference / RMS (last half): {diff:.2%}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
