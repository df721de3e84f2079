"""Calibration of what the paper leaves unknown, against its Figs. 3 and 6 (7009C, 10000 rpm).

Clearance fit (Fig. 3): two unknowns, the line-contact constant k of Eq. (3) and the pedestal
temperature rise at the reference speed (which, through Eq. (1), sets how far the clearance
opens at speed), for two printed targets: 161.91 kN/mm at C_0 = 0 um, 64.87 kN/mm at 10 um.

Interference fit (Fig. 6): one unknown, the temperature rise of the inner ring, balls and shaft
(the paper's thermal model is not given), for two targets, 222.3 kN/mm at 2 um and 245.14 kN/mm
at 20 um: it is chosen so that the two relative errors are equal and opposite (the smallest
worst error one temperature can give; a temperature shifts every interference alike, so the
curve's slope is the model's own).

``python -m spindle_sim.core.paper_fit`` prints the values to write into config/spindle_model.yaml.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
from scipy.optimize import brentq, fsolve

from .clearance import outer_ring_stiffness
from .params import RPM, UM, SpindleModel, load_model

FIG3_TARGETS = ((0.0, 161.91e6), (10.0, 64.87e6))   # (C_0 um, k_b N/m), 7009C, 10000 rpm
FIG3_SPEED_RPM = 10000.0
FIG6_TARGETS = ((2.0, 222.3e6), (20.0, 245.14e6))   # (Delta I um, k_r N/m), 7009C, 10000 rpm


def calibrate_clearance(model: SpindleModel) -> tuple[float, float]:
    """(k_line, pedestal temperature rise at the reference speed) matching Fig. 3 exactly."""
    speed = FIG3_SPEED_RPM * RPM

    def residual(p):
        m = replace(model, contact_k=math.exp(p[0]),
                    temperatures=replace(model.temperatures, pedestal=p[1]))
        return [outer_ring_stiffness(m, 'left', c * UM, speed) / k - 1.0 for c, k in FIG3_TARGETS]

    p, info, ok, msg = fsolve(residual, [math.log(model.contact_k), model.temperatures.pedestal],
                              full_output=True, xtol=1e-12)
    if ok != 1 or np.max(np.abs(residual(p))) > 1e-8:
        raise ValueError(f'Fig. 3 calibration did not converge: {msg}')
    return math.exp(p[0]), float(p[1])


def fig6_errors(model: SpindleModel) -> list:
    """Relative errors of the model against the two Fig. 6 values."""
    from .interference import inner_ring_stiffness
    speed = FIG3_SPEED_RPM * RPM
    return [inner_ring_stiffness(model, 'left', i * UM, speed) / k - 1.0 for i, k in FIG6_TARGETS]


def calibrate_inner_temperature(model: SpindleModel) -> float:
    """Inner ring = ball = shaft temperature rise (K) at the reference speed for Fig. 6."""
    def with_t(t):
        return replace(model, temperatures=replace(model.temperatures, inner_ring=t, ball=t,
                                                   shaft=t))
    return float(brentq(lambda t: sum(fig6_errors(with_t(t))), 0.0, 40.0, xtol=1e-4))


def main() -> int:
    model = load_model()
    t_in = calibrate_inner_temperature(model)
    k, tp = calibrate_clearance(model)
    print(json.dumps({'clearance_contact.k_line': float(f'{k:.5g}'),
                      'temperatures.pedestal': round(tp, 3),
                      'temperatures.inner_ring = ball = shaft': round(t_in, 2)}))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
