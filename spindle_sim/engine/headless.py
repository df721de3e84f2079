"""The engine without ROS: ``spindle-sim simulate`` (analysis) and ``simulate --out`` (MCAP).

Both run :class:`.pipeline.Simulation` / :class:`.integrator.Integrator` at
``real_time_factor`` 0 on the node's own parameter values (:func:`values_for` fills them from
the command line and validates them with the node's validator), so a recording made here is
the node's recording: the same topics, types, QoS, layout and, for the same settings and seed,
the same samples. Memory does not grow with the duration: samples are analysed and written
chunk by chunk.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from ..core.analysis import HarmonicFit, OrbitExtent
from ..core.params import RUN_RANGES, check_range
from ..core.rotor import DEFAULT_ROTOR, rotor_model
from ..interface import TOPICS, recorded_keys
from . import settings as S
from .integrator import CHUNK_BLOCKS, Integrator, probe_xy
from .point import STREAM_RATES, check_step, check_stream_rates

HARMONIC_ORDERS = (0.5, 1.0, 2.0, 3.0)


class StderrLog:
    """A logger for the headless paths: info and warnings on stderr when ``verbose``."""

    def __init__(self, verbose: bool = True):
        self.verbose = verbose

    def _say(self, level, text):
        if self.verbose:
            print(f'[spindle-sim] {level}: {text}', file=sys.stderr)

    def info(self, text):
        self._say('info', text)

    def warning(self, text):
        self._say('warning', text)

    def error(self, text):
        self._say('error', text)


def values_for(model, *, step_s: float = 1e-5, ideal_vibrometer: bool = False,
               analysis: bool = False, **overrides) -> dict:
    """The node's parameter values with ``overrides`` (parameter names), the sample rate from
    ``step_s`` and real_time_factor 0, validated as the node validates them.

    ``analysis``: for a run analysed here (``simulate`` without ``--out``, ``spectrum``,
    ``orbit``), which makes no messages and uses no vibrometer: the message rates and the
    vibrometer's low-pass that ``overrides`` leave unset follow the sample rate (the nearest
    whole fraction, the highest bandwidth allowed), so that any step of the step rule
    (:func:`.point.check_step`) runs; a recording keeps the node's and must fit them."""
    fs = check_step(step_s)
    v = dict(S.defaults(), **S.model_defaults(model))
    fitted = ('wideband_rate_hz',) + (STREAM_RATES if analysis else ())
    for k in fitted:                    # unset: the nearest whole fraction of this rate
        if overrides.get(k) is None:
            v[k] = fs / max(1, round(fs / v[k]))
    if analysis and overrides.get('vibrometer.bandwidth_hz') is None:
        v['vibrometer.bandwidth_hz'] = min(v['vibrometer.bandwidth_hz'],
                                           S.BANDWIDTH_FRACTION * fs)
    check_stream_rates(step_s, fs, v)
    v.update({k: val for k, val in overrides.items() if val is not None})
    v.update(sample_rate_hz=fs, real_time_factor=0.0)
    if ideal_vibrometer:
        v.update(S.IDEAL_VIBROMETER)
    S.validate(v, list(v), model)
    return v


def samples_for(values: dict, duration_s: float) -> int:
    """Samples of ``duration_s`` (validated as every run's: positive, finite, <= 3600 s)."""
    d = check_range('duration_s', duration_s, *RUN_RANGES['duration_s'])
    n = int(round(d * values['sample_rate_hz']))
    if n < 1:
        raise ValueError(f'duration_s={duration_s!r} is shorter than one sample')
    return n


def with_scenario(model, values: dict, path: str):
    """(scenario, values with its parameters) for ``path``, validated against ``values``
    (the node's parameters otherwise) as the node validates its ``scenario_file``."""
    from .scenario import load_scenario
    scenario = load_scenario(path, model, values)
    v = dict(values, **scenario.parameters)
    v['scenario_file'] = str(path)
    S.validate(v, list(v), model)
    return scenario, v


def record(model, values: dict, path: str, duration_s: float, compression: str = 'none',
           progress=None, rotor=None, log=None, overwrite: bool = False,
           scenario=None) -> dict:
    """Simulate ``duration_s`` and write the node's topics to ``path`` (MCAP; an existing
    file only with ``overwrite``). SIGINT / SIGTERM (in the main thread) end the run early
    with the file finalized: ``stopped_by`` names the signal."""
    import os
    import signal
    import threading
    total = samples_for(values, duration_s)
    if values['speed_rpm'] <= 0:
        raise ValueError('speed_rpm must be > 0 to record a rotating spindle')
    if not overwrite and os.path.exists(path):
        raise FileExistsError(f'{path}: exists; give another name or --force to replace it')
    from .pipeline import Simulation
    from .sinks import McapSink
    sim = Simulation(values, model, None, log or StderrLog(False), rotor, scenario=scenario)
    stopped = []

    def stop(signum, frame):
        stopped.append(signum)
        sim.interrupt()
    main = threading.current_thread() is threading.main_thread()
    old = {s: signal.signal(s, stop) for s in (signal.SIGINT, signal.SIGTERM)} if main else {}
    t0 = time.perf_counter()
    try:
        keys = recorded_keys([t.key for t in TOPICS], scenario is not None)
        with McapSink(path, keys, compression=compression, overwrite=overwrite) as sink:
            sim.sink = sink
            sim.run(total, diagnostics_every=int(round(values['sample_rate_hz'])),
                    progress=progress)
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    total = sim.stats['published_index']
    wall = time.perf_counter() - t0
    fs = values['sample_rate_hz']
    return {'path': str(path), 'simulated_s': round(total / fs, 9), 'wall_s': wall,
            'real_time_factor': total / fs / wall, 'samples': total,
            'stopped_by': stopped[0] if stopped else None,
            'messages': {TOPIC_NAMES[k]: n for k, n in sink.counts.items()}}


def params_file_values(path) -> dict:
    """The parameters of a ROS 2 params file (``/**:`` or ``spindle_sim:`` with
    ``ros__parameters``, nested names joined by '.'); ValueError naming unknown ones."""
    import yaml
    with open(path, encoding='utf-8') as f:
        doc = yaml.safe_load(f) or {}
    params = {}
    for node in doc.values() if isinstance(doc, dict) else ():
        if isinstance(node, dict) and isinstance(node.get('ros__parameters'), dict):
            params.update(node['ros__parameters'])
    if not params:
        raise ValueError(f'params_file={str(path)!r}: no ros__parameters in it')

    def flat(d, prefix=''):
        for k, v in d.items():
            if isinstance(v, dict):
                yield from flat(v, f'{prefix}{k}.')
            else:
                yield f'{prefix}{k}', v
    out = dict(flat(params))
    unknown = sorted(set(out) - set(S.SPEC) - {'use_sim_time'})
    if unknown:
        raise ValueError(f'params_file={str(path)!r}: not parameters of spindle_sim: '
                         f'{", ".join(unknown)}')
    out.pop('use_sim_time', None)
    return out


def steady(model, values: dict, duration_s: float, transient_s: float, data: str | None = None,
           progress=None, rotor=None, log=None, plot_points: int = 0,
           keep_probe: bool = False) -> dict:
    """Simulate and analyse the probe's true motion after ``transient_s``, chunk by chunk:
    orbit extent, harmonics (0.5X-3X), natural frequencies, equilibrium, supports (SI);
    every state written to ``data`` (.csv / .npy / .npz) as it comes; about ``plot_points``
    evenly spaced probe samples kept for a figure (``summary['plot']``: t, (N, 2));
    ``keep_probe``: every probe sample after the transient kept (``summary['probe']``, (N, 2),
    m: what ``spectrum`` and ``orbit`` analyse further)."""
    from ..io.columns import ColumnWriter
    rotor = rotor or rotor_model(values.get('rotor_model', DEFAULT_ROTOR), model,
                                 values.get('integrator', 'auto'))
    total = samples_for(values, duration_s)
    if not values['speed_rpm'] > 0:
        raise ValueError('speed_rpm must be > 0 to analyse a rotating spindle')
    fs = values['sample_rate_hz']
    skip = int(round(transient_s * fs))
    f_rot = values['speed_rpm'] / 60.0
    # every state only when it is written out; else the probe's rows (the flexible rotor's
    # exponential integrator then makes no more of each sample)
    integ = Integrator(values, model, rotor, log or StderrLog(False),
                       values.get('probe_station') or None,
                       outputs='state' if data else 'probe')
    fit = HarmonicFit(fs, f_rot, HARMONIC_ORDERS, total - skip, channels=2)
    ext = OrbitExtent()
    names = ['t_s'] + [f'{n}_m' for n in rotor.dof_names]
    writer = ColumnWriter(data, names, total) if data else None
    stride = max(1, total // plot_points) if plot_points else 0
    kept_t, kept, probe = [], [], []
    done = 0
    try:
        while done < total:
            blk = integ.chunk(CHUNK_BLOCKS, sync=True, most=total - done)
            n = blk.states.shape[0]
            xy = probe_xy(blk, rotor, integ.station)
            a = max(0, skip - done)
            if a < n:
                ext.add(xy[a:])
                fit.add(xy[a:])
                if keep_probe:
                    probe.append(xy[a:].copy())
            if writer or stride:                 # sample times, only when kept
                t = np.arange(done + 1, done + n + 1) / fs
            if writer:
                writer.write([t, *blk.states[:, :rotor.n_dof].T])
            if stride:
                sel = (np.arange(done, done + n) % stride) == 0
                kept_t.append(t[sel])
                kept.append(xy[sel])
            done += n
            if progress:
                progress(done / total)
        path = writer.close() if writer else None
    except BaseException:
        if writer:
            writer.abort()
        raise
    summary = ext.summary()
    for j, axis in enumerate('xy'):
        summary[f'harmonics_{axis}'] = {o: a for o, (a, _) in fit.result(j).items()}
    summary['rotation_frequency'] = f_rot
    summary['natural_frequencies'] = [float(f) for f in integ.info['natural_hz']]
    summary['equilibrium'] = [float(u) for u in integ.rest[:rotor.n_dof]]
    summary['support'] = [dict(side=side, bearing=model.bearing(side).name, **d)
                          for side, d in integ.info['supports'].items()]
    summary['dof_names'] = tuple(rotor.dof_names)
    summary['probe_station'] = integ.station
    summary['divergences'] = integ.divergences
    if integ.divergences:
        summary['last_divergence'] = integ.last_divergence
    summary['data'] = path
    if stride:
        summary['plot'] = (np.concatenate(kept_t), np.concatenate(kept))
    if keep_probe:
        summary['probe'] = (np.concatenate(probe) if probe else np.empty((0, 2)))
    return summary


TOPIC_NAMES = {t.key: t.absolute for t in TOPICS}

__all__ = ['values_for', 'samples_for', 'record', 'steady', 'params_file_values',
           'StderrLog', 'with_scenario']
