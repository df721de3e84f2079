"""Campbell diagram: whirl frequencies against speed, linearised about the static equilibrium
at each speed (the bore contacts' tangent stiffness, the speed's inner-ring stiffness and the
gyroscopic matrix included), for either rotor model; critical speeds where a whirl line
crosses the 1X or 2X line. The diagram is drawn by
:func:`spindle_sim.features.figures.plots.plot_campbell` (no matplotlib in the core)."""

from __future__ import annotations

import math

import numpy as np

from ..params import RPM, UM, OperatingPoint
from .fe import whirl_forward


def _linearised(rotor, system, rest):
    if rotor.name == 'flexible':
        from .model import state_matrix
        n = system.n
        A = state_matrix(system, rest[:n])
        ns = len(rotor.stations)
        xs = [2 * i for i in range(ns)] + [n - 4, n - 2]
        return A, n, xs, [x + 1 for x in xs]
    from .. import dynamics as dyn
    A = dyn.linearised_matrix(system, np.asarray(rest), system.speed)
    return A, dyn.NDOF, [0, 2, 4], [1, 3, 5]


def campbell(rotor, model, speeds_rpm, clearance_um: float = 6.0,
             interference_um: float = 10.0, n_modes: int = 6) -> dict:
    """{'speed_rpm', 'forward_hz' (S, n), 'backward_hz' (S, n), 'critical'}: the lowest
    ``n_modes`` forward and backward whirl frequencies at each speed (NaN where fewer)."""
    speeds = np.asarray(speeds_rpm, dtype=float)
    ops = [OperatingPoint(speed=max(s, 1.0) * RPM, clearance=clearance_um * UM,
                          interference=interference_um * UM) for s in speeds]
    systems = rotor.build_many(model, ops)
    fwd = np.full((len(speeds), n_modes), np.nan)
    bwd = np.full((len(speeds), n_modes), np.nan)
    for k, system in enumerate(systems):
        rest = rotor.equilibrium(system)
        A, n, xs, ys = _linearised(rotor, system, rest)
        lam, vec = np.linalg.eig(A)
        sel = lam.imag > 1e-6
        lam, vec = lam[sel], vec[:n, sel]
        order = np.argsort(lam.imag)
        lam, vec = lam[order], vec[:, order]
        f = lam.imag / (2 * math.pi)
        is_f = whirl_forward(vec, xs=xs, ys=ys)
        a, b = f[is_f][:n_modes], f[~is_f][:n_modes]
        fwd[k, :len(a)] = a
        bwd[k, :len(b)] = b
    return dict(speed_rpm=speeds, forward_hz=fwd, backward_hz=bwd,
                critical=critical_speeds(speeds, fwd, bwd))


def critical_speeds(speeds, fwd, bwd, orders=(1.0, 2.0)) -> list:
    """Crossings of each whirl line with the order lines (linear interpolation in speed)."""
    out = []
    for whirl, table in (('forward', fwd), ('backward', bwd)):
        for mode in range(table.shape[1]):
            for order in orders:
                d = table[:, mode] - order * speeds / 60.0
                for i in range(len(speeds) - 1):
                    if np.isfinite(d[i]) and np.isfinite(d[i + 1]) and d[i] * d[i + 1] < 0:
                        t = d[i] / (d[i] - d[i + 1])
                        rpm = speeds[i] + t * (speeds[i + 1] - speeds[i])
                        out.append(dict(whirl=whirl, mode=mode + 1, order=order,
                                        speed_rpm=float(rpm),
                                        frequency_hz=float(order * rpm / 60.0)))
    return sorted(out, key=lambda c: c['speed_rpm'])
