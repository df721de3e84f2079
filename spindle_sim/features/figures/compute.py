"""``spindle-sim figures OUTDIR``: every paper-figure analogue (Figs. 3, 6, 9-19) in one go.

Computes with the core the data of each figure and the paper's numbers next to ours (the table
MODEL.md quotes, ``summary.json``); :mod:`.plots` draws each step from the data it returns, the
command line (:mod:`.cli`) writes the summary.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ...core import SWEEP_ROTOR
from ...core import analysis as an
from ...core.clearance import outer_ring_stiffness
from ...core.interference import inner_ring_stiffness_table
from ...core.params import RPM, UM, SpindleModel, validate_inputs, with_inputs


STEP_S = 1e-5                  # the sample period of the figures' runs, s
STEP_RATE = 1.0 / STEP_S


class PointRun:
    """One operating point's steady run through the engine: the probe after the transient."""

    def __init__(self, summary: dict, sample_rate: float, skip: int):
        self.summary = summary                 # the engine's orbit and harmonics (SI)
        self.sample_rate = sample_rate
        self.xy = summary['probe']             # (N, 2) m, x and y at the probe
        self.t = (skip + 1 + np.arange(self.xy.shape[0])) / sample_rate

    def signal(self, axis: str = 'y') -> np.ndarray:
        """The probe's 'x' or 'y' after the transient (m)."""
        return self.xy[:, 'xy'.index(axis)]


def _op(n, c, i):
    return validate_inputs(n, c, i)


def _um(v):
    return float(v) * 1e6


class FigureSet:
    """Computes the figures' data and the paper-vs-model table into ``outdir``; ``quick`` uses
    coarser sweeps (for tests)."""

    def __init__(self, model: SpindleModel, outdir, quick=False, progress=None, threads=None,
                 rotor: str = SWEEP_ROTOR):
        from ...core.rotor import rotor_model
        self.model = model
        self.rotor = rotor_model(rotor, model)
        j = self.rotor.probe_index()
        self.jy = j + 1                                    # the probe's y coordinate
        self.xl, self.yl = self.rotor.dof_names[j:j + 2]   # its labels: x_r, y_r if lumped
        self.out = Path(outdir)
        self.out.mkdir(parents=True, exist_ok=True)
        self.quick = quick
        self.progress = progress or (lambda msg: None)
        self.threads = threads
        self.files = []
        self.compare = []

    # helpers
    def _cmp(self, what, paper, ours, unit, note=''):
        self.compare.append({'quantity': what, 'paper': paper, 'ours': ours, 'unit': unit,
                             'note': note})

    def _sweep(self, ops, revs=300, skip=200, start='equilibrium', model=None):
        if self.quick:
            revs, skip = min(revs, 60), min(skip, 40)
        return an.sweep(model or self.model, ops, n_rev=revs, n_skip=skip, start=start,
                        threads=self.threads, rotor=self.rotor)

    def _values(self, op, start):
        """The engine's validated parameter values of ``op`` on this rotor (step 1e-5 s)."""
        from ...engine import headless as H
        return H.values_for(self.model, step_s=STEP_S, analysis=True,
                            speed_rpm=op.speed_rpm, clearance_um=_um(op.clearance),
                            interference_um=_um(op.interference), rotor_model=self.rotor.name,
                            probe_station=self.rotor.station(None), start=start)

    def _steady(self, op, duration=1.0, transient=0.5, start='equilibrium'):
        """The probe after ``transient`` s of a ``duration`` s run from ``start``, through the
        engine's steady run (:func:`spindle_sim.engine.headless.steady`: its validation, step
        rule and analysis)."""
        from ...engine import headless as H
        if self.quick:
            duration, transient = min(duration, 0.3), min(transient, 0.15)
        values = self._values(op, start)
        s = H.steady(self.model, values, duration, transient, rotor=self.rotor,
                     keep_probe=True)
        if s['divergences']:
            raise RuntimeError(f'{op.speed_rpm:g} rpm, C0 {_um(op.clearance):g} um, '
                               f'dI {_um(op.interference):g} um: the run diverged '
                               f'({s["last_divergence"]}); no figure from it')
        return PointRun(s, values['sample_rate_hz'], int(round(transient * STEP_RATE)))

    def _states(self, op, duration, transient):
        """Every state after ``transient`` s of a ``duration`` s run from the equilibrium, at
        the engine's step rule (:func:`spindle_sim.engine.point.run_point`)."""
        from ...engine.point import run_point
        if self.quick:
            duration, transient = min(duration, 0.3), min(transient, 0.15)
        skip = int(round(transient * STEP_RATE))
        states, _ = run_point(self.rotor, self.model, op, STEP_RATE,
                              int(round(duration * STEP_RATE)))
        return states[skip:]

    # figures: each step computes its data (arrays in display units, labels) and records the
    # paper-vs-model rows; :mod:`.plots` draws the step from that data
    def fig03_06(self):
        m = self.model
        speeds = [0.0, 5000.0, 10000.0, 15000.0, 20000.0]
        c = np.linspace(0, 12, 25)
        outer = {n: [outer_ring_stiffness(m, 'left', ci * UM, n * RPM) for ci in c]
                 for n in speeds}
        i = np.linspace(2, 22, 11)
        k = inner_ring_stiffness_table(m, 'left', i * UM, np.array(speeds) * RPM)
        s = 10000 * RPM
        self._cmp('Fig. 3 k_b, 7009C, 10000 rpm, C0 0 um', 161.91,
                  outer_ring_stiffness(m, 'left', 0.0, s) / 1e6, 'kN/mm', 'calibrated (k, T_p)')
        self._cmp('Fig. 3 k_b, 7009C, 10000 rpm, C0 10 um', 64.87,
                  outer_ring_stiffness(m, 'left', 10 * UM, s) / 1e6, 'kN/mm',
                  'calibrated (k, T_p)')
        k10 = inner_ring_stiffness_table(m, 'left', np.array([2.0, 20.0]) * UM, [s])[0]
        self._cmp('Fig. 6 k_r, 7009C, 10000 rpm, dI 2 um', 222.3, k10[0] / 1e6, 'kN/mm',
                  'inner temperature calibrated to both points (one unknown)')
        self._cmp('Fig. 6 k_r, 7009C, 10000 rpm, dI 20 um', 245.14, k10[1] / 1e6, 'kN/mm',
                  'inner temperature calibrated to both points (one unknown)')
        return {'clearance_um': c, 'outer': outer, 'interference_um': i,
                'inner': {n: k[a] for a, n in enumerate(speeds)}}

    def fig09_11(self):
        n_speeds = 100 if self.quick else 400
        speeds = np.linspace(1000, 20000, n_speeds)
        fits = [(4.0, 10.0), (4.0, 12.0), (2.0, 10.0)]
        results = {}
        for c, i in fits:
            self.progress(f'bifurcation C0 {c:g} dI {i:g}')
            ops = [_op(n, c, i) for n in speeds]
            results[(c, i)] = self._sweep(ops)
        r = results[(4.0, 10.0)]
        data = {'speeds': speeds, 'sections': r.sections[:, :, self.jy],
                'max_um': {self.xl: r.max_amplitude('x') * 1e6,
                           self.yl: r.max_amplitude('y') * 1e6},
                'fits_max_y_um': {f'C0 {c:g}, dI {i:g}': res.max_amplitude('y') * 1e6
                                  for (c, i), res in results.items()},
                'yl': self.yl}
        # route: motion classes against speed
        route = _route(speeds, r.motions)
        self.route = route
        j = _first_peak(r.max_amplitude('x'))
        self._cmp('Fig. 9 first amplitude peak (first critical)', 7450.0,
                  float(speeds[j]) if j is not None else None, 'rpm',
                  f'first local maximum of max|{self.xl}| (2X meets the ring pendulum mode)')
        nonper = [seg for seg in route if seg['motion'] == 'quasi-periodic/chaotic']
        self._cmp('Fig. 9 first non-periodic speed', 7950.0,
                  nonper[0]['from_rpm'] if nonper else None, 'rpm')
        for (c, i), paper in (((4.0, 12.0), 22.32), ((4.0, 10.0), 24.16), ((2.0, 10.0), None)):
            res = results[(c, i)]
            j = _first_peak(res.max_amplitude('x'))
            self._cmp(f'Fig. 11 first-critical speed, C0 {c:g} dI {i:g}', None,
                      float(speeds[j]) if j is not None else None, 'rpm')
            self._cmp(f'Fig. 11 peak amplitude at first critical, C0 {c:g} dI {i:g}', paper,
                      _um(res.max_amplitude('y')[j]) if j is not None else None, 'um',
                      f'max |{self.yl}| (sag included) at the first max|{self.xl}| peak; the '
                      'paper also prints 26.77 um for a 4 um clearance: its values do not map '
                      'uniquely to its three fits')
        return data

    def fig10(self):
        paper = {5000: 'period-1', 9000: 'chaotic', 13000: 'period-2', 15000: 'period-4'}
        panels = []
        for n in paper:
            op = _op(n, 4.0, 10.0)
            res = self._sweep([op])
            st = self._states(op, duration=0.6, transient=0.4)
            m = res.motions[0]
            sec = res.sections[0]
            panels.append({'x': self.rotor.probe(st)[:, 0],
                           'v': self.rotor.probe_velocity(st)[:, 0],
                           'px': self.rotor.probe(sec)[:, 0],
                           'pv': self.rotor.probe_velocity(sec)[:, 0],
                           'title': f'{n} rpm: {m.label if m else "diverged"} '
                                    f'(paper {paper[n]})'})
            self._cmp(f'Fig. 10 motion at {n} rpm', paper[n], m.label if m else 'diverged', '')
        return {'panels': panels}

    def fig12_14(self):
        op = _op(10000, 4.0, 10.0)
        run = self._steady(op, duration=1.0, transient=0.5)
        fs = run.sample_rate
        f, ax_ = an.amplitude_spectrum(run.signal('x'), fs)
        _, ay = an.amplitude_spectrum(run.signal('y'), fs)
        data = {'t': run.t[:3000], 'series': {self.xl: run.signal('x')[:3000],
                                                 self.yl: run.signal('y')[:3000]},
                'f': f, 'spectra': {self.xl: ax_, self.yl: ay},
                'f_rot': op.speed / (2 * math.pi), 'xl': self.xl, 'yl': self.yl}
        s = run.summary
        self._cmp('Fig. 12 fundamental frequency', 166.67, s['rotation_frequency'], 'Hz')
        self._cmp('Fig. 12 2X amplitude present (y)', 'yes', _um(s['harmonics_y'][2.0]), 'um')
        self._cmp('Fig. 12 negative y peak, from equilibrium', 24.0, -_um(s['min_y']), 'um')
        cen = self._steady(op, duration=1.0, transient=0.0, start='centre')
        self._cmp('Fig. 12 negative y peak, from bore centre (with transient)', 24.0,
                  -_um(cen.summary['min_y']), 'um')
        # Fig. 13: time series against clearance; Fig. 14: spectra against each fit
        data['fig13'] = {}
        for c in (0.0, 4.0, 8.0, 12.0):
            r = self._steady(_op(10000, c, 10.0))
            data['fig13'][f'C0 {c:g} um'] = (r.t[:2000],
                                            r.signal('y')[:2000] * 1e6)
        spectra_c, spectra_i = {}, {}
        for c in (0.0, 2.0, 4.0, 6.0, 8.0, 10.0):
            spectra_c[f'C0 {c:g} um'] = self._steady(_op(10000, c, 10.0))
        for i in (6.0, 10.0, 14.0, 18.0):
            spectra_i[f'dI {i:g} um'] = self._steady(_op(10000, 4.0, i))
        data['fig14'] = []
        for group, title in ((spectra_c, 'dI 10 um'), (spectra_i, 'C0 4 um')):
            curves = {}
            for label, r in group.items():
                f, a = an.amplitude_spectrum(r.signal('x'), r.sample_rate)
                curves[label] = a
            data['fig14'].append({'f': f, 'spectra': curves, 'f_rot': 10000 / 60,
                                  'title': f'Fig. 14 analogue ({self.xl}), 10000 rpm, {title}'})
        self._cmp('Fig. 14a 1X at C0 10 um, dI 10 um', 7.97,
                  _um(spectra_c['C0 10 um'].summary['harmonics_x'][1.0]), 'um',
                  f'{self.xl} (the larger direction)')
        r18 = self._steady(_op(10000, 4.0, 18.0))
        self._cmp('Fig. 14b 1X at C0 4 um, dI 18 um', 4.63,
                  _um(r18.summary['harmonics_x'][1.0]), 'um', self.xl)
        return data

    def fig15_16(self):
        ranges = {}
        orbits_c = {}
        for c in (0.0, 4.0, 8.0, 12.0):
            r = self._steady(_op(4000, c, 10.0))
            orbits_c[f'C0 {c:g} um'] = (r.signal('x'), r.signal('y'))
            rc = self._steady(_op(4000, c, 10.0), transient=0.0, start='centre')
            ranges[c] = (r.summary['range'], rc.summary['range'])
        orbits_i = {}
        range_i = {}
        for i in (6.0, 10.0, 14.0, 18.0):
            r = self._steady(_op(4000, 4.0, i))
            orbits_i[f'dI {i:g} um'] = (r.signal('x'), r.signal('y'))
            rc = self._steady(_op(4000, 4.0, i), transient=0.0, start='centre')
            range_i[i] = (r.summary['range'], rc.summary['range'])
        for c, paper in ((0.0, 6.0), (12.0, 26.0)):
            self._cmp(f'Fig. 15 orbit range, 4000 rpm, C0 {c:g} um, from equilibrium', paper,
                      _um(ranges[c][0]), 'um')
            self._cmp(f'Fig. 15 orbit range, 4000 rpm, C0 {c:g} um, from bore centre', paper,
                      _um(ranges[c][1]), 'um', 'transient included (notes, point 9)')
        for k, label in ((0, 'from equilibrium'), (1, 'from bore centre')):
            self._cmp(f'Fig. 16 range reduction dI 6 -> 18 um, 4000 rpm, C0 4, {label}', 1.37,
                      _um(range_i[6.0][k] - range_i[18.0][k]), 'um')
        return {'clearance': orbits_c, 'interference': orbits_i}

    def fig17_19(self):
        interf = np.arange(2.0, 22.1, 4.0 if self.quick else 2.0)
        clear = np.arange(0.0, 12.1, 2.0 if self.quick else 1.0)

        def curves(results):
            """{label: (max amplitude um, line style)} per direction of each result."""
            return {f'{label}, {d}': (res.max_amplitude(d) * 1e6, style)
                    for label, res in results.items() for d, style in (('x', '--'), ('y', '-'))}
        res17 = {}
        for c in (2.0, 4.0):
            res17[c] = self._sweep([_op(4500, c, i) for i in interf])
        for c, paper in ((2.0, 1.43), (4.0, 1.06)):
            a = res17[c].max_amplitude('x')
            self._cmp(f'Fig. 17 x max-amplitude drop dI 2 -> 22 um, C0 {c:g} um, 4500 rpm',
                      paper, _um(a[0] - a[-1]), 'um')
        res18 = {}
        for i in (4.0, 10.0, 16.0):
            res18[i] = self._sweep([_op(4500, c, i) for c in clear])
        r4 = res18[4.0]
        diff = (r4.max_amplitude('y') - r4.max_amplitude('x')) * 1e6
        self._cmp('Fig. 18 y - x max amplitude, C0 0 um, dI 4 um', 2.18, float(diff[0]), 'um')
        j10 = int(np.argmin(np.abs(clear - 10.0)))
        self._cmp('Fig. 18 y - x max amplitude, C0 10 um, dI 4 um', 6.161, float(diff[j10]),
                  'um')
        res19 = {}
        for u in (20.0, 30.0):
            mu = with_inputs(self.model, unbalance_gmm=u)
            res19[u] = self._sweep([_op(4500, c, 10.0) for c in clear], model=mu)
        return {'panels': [
            (interf, curves({f'C0 {c:g} um': r for c, r in res17.items()}),
             'interference fit (um)', 'Fig. 17 analogue: 4500 rpm'),
            (clear, curves({f'dI {i:g} um': r for i, r in res18.items()}),
             'clearance fit C0 (um)', 'Fig. 18 analogue: 4500 rpm'),
            (clear, curves({f'{u:g} g mm': r for u, r in res19.items()}),
             'clearance fit C0 (um)', 'Fig. 19 analogue: 4500 rpm, dI 10 um')]}

    def run(self, draw=None):
        """Every step in turn; ``draw(name, data, outdir) -> [paths]`` draws each step's
        figures as it ends (:func:`spindle_sim.features.figures.plots.draw`; None: the
        numbers only). Returns the summary (``figures`` writes it to summary.json)."""
        for step in (self.fig03_06, self.fig12_14, self.fig15_16, self.fig10, self.fig17_19,
                     self.fig09_11):
            self.progress(step.__name__)
            data = step()
            if draw is not None:
                self.files += draw(step.__name__, data, self.out)
        return {'rotor_model': self.rotor.name, 'probe_station': self.rotor.station(None),
                'files': self.files, 'paper_vs_model': self.compare,
                'fig09_route': getattr(self, 'route', None), 'quick': self.quick}


def vibrometer_amplitudes(s: dict) -> dict:
    """Per direction, in um, from an orbit summary (SI; min, max, mean, max_abs): the 0-peak
    amplitude about the mean, peak-to-peak, the largest distance from the bore centre."""
    out = {}
    for a in 'xy':
        lo, hi, mean = s[f'min_{a}'], s[f'max_{a}'], s[f'mean_{a}']
        out[f'zero_peak_{a}_um'] = max(hi - mean, mean - lo) * 1e6
    for a in 'xy':
        out[f'p2p_{a}_um'] = (s[f'max_{a}'] - s[f'min_{a}']) * 1e6
    for a in 'xy':
        out[f'max_abs_{a}_um'] = s[f'max_abs_{a}'] * 1e6
    return out


def fig22_rows(model, speeds, clearance_um, interference_um, rotor_model, integrator,
               probe_station, duration, transient, update=None) -> list:
    """``fig22``: one steady run per speed through the engine (the node's), each a row of the
    probe's :func:`vibrometer_amplitudes`, 1X per direction and divergences; ``update(k)``
    after each of them."""
    from ...engine import headless as H
    rows = []
    for k, n in enumerate(speeds):
        values = H.values_for(model, speed_rpm=float(n), clearance_um=clearance_um,
                              interference_um=interference_um, rotor_model=rotor_model,
                              integrator=integrator, probe_station=probe_station)
        s = H.steady(model, values, duration, transient)
        row = {'speed_rpm': float(n), 'probe_station': s['probe_station']}
        row.update(vibrometer_amplitudes(s))
        row.update({'amplitude_1x_x_um': s['harmonics_x'][1.0] * 1e6,
                    'amplitude_1x_y_um': s['harmonics_y'][1.0] * 1e6,
                    'divergences': s['divergences']})
        rows.append(row)
        if update is not None:
            update(k + 1)
    return rows


def _first_peak(a):
    """Index of the first prominent local maximum of ``a`` (None if there is none)."""
    from scipy.signal import find_peaks
    peaks, _ = find_peaks(a, prominence=0.02 * float(np.max(a)))
    return int(peaks[0]) if len(peaks) else None


def _route(speeds, motions):
    """Contiguous speed ranges of one motion class: [{'from_rpm', 'to_rpm', 'motion'}]."""
    route = []
    for n, m in zip(speeds, motions):
        kind = m.kind if m else 'diverged'
        if route and route[-1]['motion'] == kind:
            route[-1]['to_rpm'] = float(n)
        else:
            route.append({'from_rpm': float(n), 'to_rpm': float(n), 'motion': kind})
    return route


__all__ = ['FigureSet', 'fig22_rows', 'vibrometer_amplitudes']
