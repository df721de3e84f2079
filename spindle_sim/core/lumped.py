"""The paper's lumped 6-DOF rotor (Eq. 19) as a :class:`~.rotor.RotorModel`.

The rotor translates only; the two outer rings sit in their bores with the vector clearance
contact. Equations and kernels are in :mod:`.dynamics`; this module builds its systems (the one
place where support stiffness, damping and clearances are packed for it) and adapts it to the
interface. The probe sees the rotor centre.
"""

from __future__ import annotations

import numpy as np

from . import dynamics as dyn
from .clearance import contact_law
from .rotor import RotorModel, register
from .stiffness import SIDES


def _pack(model, supports, speed: float, law, tables: bool = True) -> dyn.RotorSystem:
    left, right = supports
    vals = dict(m_r=model.rotor_mass, m_bL=model.outer_ring_mass_left,
                m_bR=model.outer_ring_mass_right, K_rL=left.K_r, K_rR=right.K_r,
                C_rL=left.C_r, C_rR=right.C_r, C_bL=left.C_b, C_bR=right.C_b,
                clr_L=left.clearance, clr_R=right.clearance, unbalance=model.unbalance,
                g=model.gravity, phu=model.unbalance_phase)
    k, n, gc, hc, nb, series = law
    return dyn.assemble(vals, k, n, gc, hc, nb, series, speed, supports, tables=tables)


@register
class LumpedRotor(RotorModel):
    """Rigid, translating rotor on two supports, outer rings in their bores (6 DOF)."""

    name = 'lumped'
    dof_names = dyn.DOF_NAMES
    stations = ('rotor_centre',)
    unbalance_index = dyn.I_UNBALANCE

    def __init__(self, model=None):
        """(``model``: taken for the interface of :func:`.rotor.rotor_model`; nothing in this
        rotor depends on it before :meth:`build`.)"""

    def build(self, model, op, inner=None) -> dyn.RotorSystem:
        return _pack(model, self._supports(model, op, inner), op.speed, contact_law(model))

    def build_many(self, model, ops, tables: bool = True) -> list:
        """Inner-ring stiffness interpolated from a table over speed (one Jones solve per
        distinct fit and table speed, not per point)."""
        from .interference import inner_ring_stiffness_table
        from .stiffness import StiffnessTable
        ops = list(ops)
        speeds = np.array([op.speed for op in ops])
        grid = np.linspace(speeds.min(), speeds.max(), 41) if np.ptp(speeds) > 0 else speeds[:1]
        grid = np.unique(np.concatenate([grid, speeds])) if len(np.unique(speeds)) <= 41 \
            else grid
        interferences = np.unique([op.interference for op in ops])
        k_in = {s: inner_ring_stiffness_table(model, s, interferences, grid) for s in SIDES}
        table = StiffnessTable(grid, np.zeros(1), interferences, {}, k_in)
        law = contact_law(model)
        return [_pack(model, self._supports(model, op, lambda side, w, op=op: table.inner(
            side, w, op.interference)), op.speed, law, tables) for op in ops]

    def equilibrium(self, system) -> np.ndarray:
        return np.concatenate([dyn.static_equilibrium(system), np.zeros(dyn.NDOF)])

    def start_state(self, system, start: str, rest=None) -> np.ndarray:
        if start == 'equilibrium':
            return (self.equilibrium(system) if rest is None else np.array(rest, dtype=float))
        return dyn.initial_state(system, start)

    def natural_frequencies(self, system, rest) -> np.ndarray:
        return dyn.natural_frequencies(system, np.asarray(rest)[:dyn.NDOF])

    def check_step(self, system, rest, dt: float) -> None:
        dyn.check_step(system, np.asarray(rest)[:dyn.NDOF], dt)

    def substeps(self, system, rest, sample_period: float, most: int) -> int:
        pos = np.asarray(rest)[:dyn.NDOF]
        return next((s for s in range(1, most + 1) if dyn.rk4_stability_factor(
            system, pos, dyn.STEP_SAFETY * sample_period / s) <= 1.0 + 1e-12), most)

    def integrate(self, y, dt, nsteps, phase0, omega, alpha, system, out, stride,
                  history=None, force=None, rows=None):
        if rows is not None:
            return self._rows_of(self.integrate, rows, out, y, dt, nsteps, phase0, omega,
                                 alpha, system, stride, history, force)
        if force is not None and force.shape[0]:
            return dyn.rk4_block_nogil(y, dt, nsteps, phase0, omega, alpha,
                                       *system.kernel_args, out, stride, force, max(1, stride))
        return dyn.rk4_block_nogil(y, dt, nsteps, phase0, omega, alpha, *system.kernel_args,
                                   out, stride)

    def integrator_cached(self) -> bool | None:
        from .rotor import kernel_cached
        return kernel_cached(dyn.rk4_block_nogil)

    def good_rows(self, steps: int, stride: int) -> int:
        return ((steps - 1) // dyn.CHECK) * dyn.CHECK // stride

    def diverged(self, status: int, time: float, state) -> ValueError:
        return dyn.SimulationDiverged(status, time, np.array(state))

    def run_cases(self, systems, starts, n_rev: int, n_skip: int, dt: float, threads=None):
        return dyn.run_cases(systems, starts, n_rev, n_skip, dt, threads)

    def continue_cases(self, systems, starts, dt: float, nsteps, strides, threads=None):
        return dyn.continue_cases(systems, starts, dt, nsteps, strides, threads)

    def probe(self, states: np.ndarray, station: str | None = None) -> np.ndarray:
        self.station(station)
        return states[:, :2]


__all__ = ['LumpedRotor']
