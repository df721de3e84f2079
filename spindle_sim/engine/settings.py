"""The simulation's settings: one table of parameter specs, defaults, validation, SI settings.

No rclpy here: the ROS node turns each :class:`Spec` into a declared parameter with its
descriptor (:mod:`spindle_sim.ros.params`), and the headless paths (``spindle-sim simulate``,
``--out``) fill the same values from their flags and call the same :func:`validate`, so a bad
value gets the same message on every path.

Ranges of the five model inputs come from :data:`spindle_sim.core.params.INPUT_RANGES` and are
checked by the core's own validators (:func:`~spindle_sim.core.params.validate_inputs`,
:func:`~spindle_sim.core.params.with_inputs`, :func:`~spindle_sim.core.params.check_range`), so a
rejected value gets the same message from the node as from the ``spindle-sim`` CLI: parameter
name, value, allowed range and unit. Every other range is checked through ``check_range`` too.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from ..core.analysis import WINDOWS
from ..core.params import (DEFAULTS, GMM, INPUT_RANGES, RPM, UM, SpindleModel, check_range,
                           validate_inputs, with_inputs)
from ..core.rotor import DEFAULT_ROTOR
from ..core.vibrometer import VibrometerConfig
from ..interface import FRAME_ID, RECORDABLE

DOUBLE, INTEGER, BOOL, STRING = 'double', 'integer', 'bool', 'string'
BANDWIDTH_FRACTION = 0.45      # vibrometer.bandwidth_hz below this fraction of sample_rate_hz
_VIB = VibrometerConfig()


@dataclass(frozen=True)
class Spec:
    """One parameter: name, default (its Python type is the ROS type), unit and range."""

    name: str
    default: object
    unit: str
    description: str
    low: float | None = None
    high: float | None = None
    choices: tuple = ()
    read_only: bool = False
    # what a change touches: 'dynamics' (retune), 'unbalance', 'speed', 'vibrometer',
    # 'spectrum', 'pacing', 'block', 'diagnostics', or 'startup' (read-only)
    group: str = 'diagnostics'

    @property
    def kind(self) -> str:
        return {float: DOUBLE, int: INTEGER, bool: BOOL, str: STRING}[type(self.default)]


def _core(name: str, group: str, extra: str = '') -> Spec:
    lo, hi, unit, what = INPUT_RANGES[name]
    return Spec(name, float(DEFAULTS[name].node), unit, what + extra, lo, hi, group=group)


def _node(name: str):
    """The node's default of ``name`` in the one table (core.params.DEFAULTS)."""
    return DEFAULTS[name].node


# The embedded defaults: the inputs' from core.params.DEFAULTS (the table that says why the
# command line's differ), the engine's own here (config/spindle_sim.yaml repeats them all; a
# test keeps the two equal).
SPECS = (
    _core('speed_rpm', 'speed',
          '; a change ramps at spindle_acceleration_rpm_s with continuous unbalance phase'),
    _core('clearance_um', 'dynamics', ' (outer ring in its pedestal bore, radial)'),
    _core('interference_um', 'dynamics', ' (inner ring on the shaft)'),
    _core('unbalance_gmm', 'unbalance',
          f' (config/spindle_model.yaml: {_node("unbalance_gmm"):g} g mm)'),
    _core('preload_n', 'dynamics', f' (config/spindle_model.yaml: {_node("preload_n"):g} N)'),
    Spec('temperature_scale', 1.0, '1',
         'factor on all temperature rises of config/spindle_model.yaml (given at its reference '
         'speed, scaled with speed); 0 = isothermal', 0.0, 3.0, group='dynamics'),
    Spec('spindle_acceleration_rpm_s', 2000.0, 'rpm/s',
         'speed ramp rate for speed_rpm changes', 1.0, 100000.0, group='speed'),
    Spec('start', _node('start'), '',
         "initial state: 'equilibrium' (static rest under gravity) or 'centre' (every mass at "
         'its bore centre: falls and bounces first)', choices=('equilibrium', 'centre'),
         read_only=True, group='startup'),
    Spec('sample_rate_hz', round(1.0 / _node('step_s'), 6), 'Hz',
         'vibrometer sampling rate = rate of published samples; the RK4 step is 1/sample_rate '
         'or an integer fraction of it', 1000.0, 1000000.0, read_only=True, group='startup'),
    Spec('publish_rate_hz', 100.0, 'Hz',
         'blocks per simulated second on vibrometer/displacement (sample_rate_hz / '
         'publish_rate_hz samples each, a whole number)', 10.0, 1000.0, group='block'),
    Spec('decimated_rate_hz', 1000.0, 'Hz',
         'rate of vibrometer/displacement_decimated (sample_rate_hz / decimated_rate_hz a '
         'whole number); flat to 0.4x this rate, 80 dB anti-aliasing', 10.0, 100000.0,
         read_only=True, group='startup'),
    Spec('wideband_rate_hz', 4000.0, 'Hz',
         'rate of vibrometer/displacement_wideband (sample_rate_hz / wideband_rate_hz a '
         'whole number); flat to 0.4x this rate (1.6 kHz: 4X at 24000 rpm)', 10.0, 100000.0,
         read_only=True, group='startup'),
    Spec('real_time_factor', 1.0, '1',
         'simulated seconds per wall-clock second; 0 = as fast as possible', 0.0, 100.0,
         group='pacing'),
    Spec('spectrum_window', 'hann', '', 'window of vibrometer/spectrum',
         choices=WINDOWS, group='spectrum'),
    Spec('spectrum_size', 16384, 'samples',
         'samples per spectrum (bin spacing sample_rate_hz / spectrum_size)', 64, 262144,
         group='spectrum'),
    Spec('spectrum_rate_hz', 2.0, 'Hz', 'spectra per simulated second', 0.01, 50.0,
         group='spectrum'),
    Spec('amplitude_limit_um', 10.0, 'um',
         '/diagnostics WARN above this 0-peak amplitude (half peak-to-peak, measured)', 0.0,
         1000.0),
    Spec('critical_speed_margin', 0.05, '1',
         '/diagnostics WARN when 1X is within this fraction of a linearised natural frequency',
         0.0, 0.5),
    Spec('record_path', '', '',
         'MCAP file, or folder for a time-stamped file, to record the published topics to '
         '(rosbag2 format); empty = not recording; a change finalizes the current file and '
         'opens the new one', group='recording'),
    Spec('record_topics', '', '',
         'comma-separated topics to record (e.g. vibrometer/displacement,/clock); empty = all',
         group='recording'),
    Spec('record_compression', 'none', '', 'chunk compression of recordings',
         choices=('none', 'zstd', 'lz4'), group='recording'),
    Spec('rotor_model', DEFAULT_ROTOR, '',
         "rotor model: 'flexible' (FE shaft with tilt, bearings at their stations, probe at "
         "the shaft end) or 'lumped' (the paper's 6-DOF rotor, probe at the rotor centre)",
         choices=('lumped', 'flexible'), read_only=True, group='startup'),
    Spec('integrator', _node('integrator'), '',
         "integrator: 'auto' (the rotor model's default: flexible 'exponential', lumped "
         "'rk4'), 'exponential' (exponential Adams, 4th order, in modal coordinates; flexible "
         "only) or 'rk4' (classical RK4, the reference)",
         choices=('auto', 'exponential', 'rk4'), read_only=True, group='startup'),
    Spec('model_config', '', '',
         'spindle model YAML (as --config of the command line, e.g. the calibrated_model.yaml '
         'that spindle-sim calibrate writes); empty = the packaged config/spindle_model.yaml',
         read_only=True, group='startup'),
    Spec('probe_station', '', '',
         "axial station the vibrometer looks at; empty = the model's default (lumped: "
         "rotor_centre; flexible: shaft_end, or front_bearing, motor_rotor, rear_bearing)",
         read_only=True, group='startup'),
    Spec('frame_id', FRAME_ID, '', 'frame of all vibrometer messages',
         read_only=True, group='startup'),
    Spec('scenario_file', '', '',
         'scenario YAML to play from the start (config/scenarios/, docs/scenarios.md): speed '
         'profiles, fit drift, unbalance steps, bearing defects, on scenario/events as they '
         'happen; empty = none', read_only=True, group='startup'),
    Spec('vibrometer.runout_um', round(_VIB.runout / UM, 9), 'um',
         '1X amplitude of the eccentricity of the measured track (rotating vector)', 0.0, 100.0,
         group='vibrometer'),
    Spec('vibrometer.speckle_um', round(_VIB.speckle / UM, 9), 'um',
         '1X amplitude of speckle pseudo-vibration; order h has speckle_um / h', 0.0, 10.0,
         group='vibrometer'),
    Spec('vibrometer.speckle_harmonics', _VIB.harmonics, '1',
         'speckle orders 1 .. n', 1, 100, group='vibrometer'),
    Spec('vibrometer.noise_floor_pm_rthz', round(_VIB.noise_density * 1e12, 9), 'pm/sqrt(Hz)',
         'white displacement noise, one-sided amplitude spectral density', 0.0, 1.0e6,
         group='vibrometer'),
    Spec('vibrometer.bandwidth_hz', _VIB.bandwidth, 'Hz',
         'decoder / recorder low-pass, -3 dB (Butterworth); below 0.45 sample_rate_hz', 10.0,
         450000.0, group='vibrometer'),
    Spec('vibrometer.filter_order', _VIB.filter_order, '1', 'Butterworth order of the low-pass',
         1, 8, group='vibrometer'),
    Spec('vibrometer.resolution_nm', round(_VIB.resolution * 1e9, 9), 'nm',
         'quantization step (fringe interpolation)', 0.0, 1000.0, group='vibrometer'),
    Spec('vibrometer.range_um', round(_VIB.range / UM, 9), 'um', 'output clipped to +-range', 0.01,
         10000.0, group='vibrometer'),
    Spec('vibrometer.seed', _VIB.seed, '1', 'seed of runout / speckle phases and noise', 0,
         2 ** 31 - 1, group='vibrometer'),
) + tuple(
    Spec(f'vibrometer.{part}_enabled', True, '', f'switch for the {part} of the vibrometer model',
         group='vibrometer')
    for part in ('runout', 'speckle', 'noise', 'lowpass', 'quantization', 'clipping'))

SPEC = {s.name: s for s in SPECS}


def defaults() -> dict:
    return {s.name: s.default for s in SPECS}


def model_defaults(model: SpindleModel) -> dict:
    """The defaults a model file sets (--config, model_config): its unbalance and preload stand
    in for the packaged file's as the node's defaults of unbalance_gmm and preload_n."""
    return {'unbalance_gmm': round(model.unbalance / GMM, 9), 'preload_n': float(model.preload)}


def _whole(name: str, ratio: float, what: str) -> None:
    if not (ratio >= 1.0 and abs(ratio - round(ratio)) < 1e-9 * ratio):
        raise ValueError(f'{name}: {what} = {ratio:g} must be a whole number >= 1')


def validate(values: dict, changed, model: SpindleModel, speed_now_rpm: float | None = None):
    """Raise ValueError (name, value, allowed range) for the first bad value in ``changed``.

    ``values`` holds every parameter as it would be after the change. Cross-checks: the fits at
    the target and current speed (the clearance must stay open under thermal growth), whole
    numbers of samples per block and per decimated sample, the low-pass below Nyquist.
    """
    changed = list(changed)
    for name in changed:
        spec = SPEC.get(name)
        if spec is None:
            raise ValueError(f'{name}: not a parameter of spindle_sim')
        v = values[name]
        if spec.choices and v not in spec.choices:
            raise ValueError(f'{name}={v!r}: allowed {", ".join(spec.choices)}')
        if spec.low is not None:
            if name in INPUT_RANGES:
                check_range(name, v)
            else:
                check_range(name, v, spec.low, spec.high, spec.unit)
    if 'record_topics' in changed:
        record_topics(values['record_topics'])
    if 'record_path' in changed and '\0' in str(values['record_path']):
        raise ValueError('record_path: a path cannot hold a NUL byte (\\0); allowed: a file or '
                         "folder name, or '' for no recording")
    if {'rotor_model', 'probe_station', 'integrator'} & set(changed):
        from ..core.rotor import rotor_model
        rotor_model(values['rotor_model'], integrator=values.get('integrator', 'auto')).station(
            values['probe_station'] or None)
    # the core's validators, as the CLI calls them
    op = validate_inputs(values['speed_rpm'], values['clearance_um'], values['interference_um'])
    m = model_for(model, values)
    touched = set(changed) & {'speed_rpm', 'clearance_um', 'temperature_scale', 'preload_n'}
    if touched or speed_now_rpm is None:
        from ..core.stiffness import check_clearance_domain
        speeds = {op.speed} | ({speed_now_rpm * RPM} if speed_now_rpm is not None else set())
        for w in speeds:
            check_clearance_domain(m, replace(op, speed=w))
    if touched | (set(changed) & {'unbalance_gmm'}) or speed_now_rpm is None:
        check_unbalance_force(m, op, values, speed_now_rpm)
        check_rattling(m, op, values)
    fs = values['sample_rate_hz']
    _whole('publish_rate_hz', fs / values['publish_rate_hz'],
           'sample_rate_hz / publish_rate_hz (samples per block)')
    _whole('decimated_rate_hz', fs / values['decimated_rate_hz'],
           'sample_rate_hz / decimated_rate_hz (decimation factor)')
    _whole('wideband_rate_hz', fs / values['wideband_rate_hz'],
           'sample_rate_hz / wideband_rate_hz (decimation factor)')
    check_range('vibrometer.bandwidth_hz', values['vibrometer.bandwidth_hz'], 10.0,
                BANDWIDTH_FRACTION * fs, f'Hz ({BANDWIDTH_FRACTION:g} sample_rate_hz)')
    vibrometer_config(values).validate()
    return op




def check_unbalance_force(model: SpindleModel, op, values: dict, speed_now_rpm=None) -> None:
    """Refuse an unbalance whose rotating force U w^2 at the highest speed of the run (target or
    current) exceeds what either support's bore contact holds within the contact table's reach
    (the dynamics stops such a run as diverged): the combination is named, with the largest
    unbalance allowed at that speed."""
    import math

    from ..core.clearance import TABLE_REACH, contact_law, effective_clearance, support_force
    w = max(op.speed, (speed_now_rpm or 0.0) * RPM)
    force = model.unbalance * w * w
    if force == 0.0:
        return
    k, n, gc, hc, nb, series = contact_law(model)
    cap = math.inf
    for side in ('left', 'right'):
        c = effective_clearance(model, side, op.clearance, w)
        c_s = c * nb if series else c
        cap = min(cap, abs(support_force(c_s + TABLE_REACH, 0.0, c, k, n, gc, hc, nb,
                                         series)[0]))
    if force > cap:
        raise ValueError(
            f'unbalance_gmm={values["unbalance_gmm"]!r} at speed_rpm={w / RPM:g}: a rotating '
            f'force of {force:.0f} N, beyond the {cap:.0f} N a support holds within the bore '
            f'contact model at clearance_um={values["clearance_um"]:g}; allowed unbalance at '
            f'this speed up to {cap / (w * w) / GMM:.0f} g mm (or a lower speed)')


def spec_for(name: str, values: dict) -> Spec:
    """The spec of ``name`` with the range that the read-only ``values`` (set at start-up)
    make exact: ``vibrometer.bandwidth_hz`` up to BANDWIDTH_FRACTION x sample_rate_hz (so a
    descriptor never advertises a maximum that the validator refuses)."""
    spec = SPEC[name]
    if name == 'vibrometer.bandwidth_hz' and 'sample_rate_hz' in values:
        spec = replace(spec, high=max(spec.low, BANDWIDTH_FRACTION *
                                      float(values['sample_rate_hz'])))
    return spec


TRIAL_S = 0.4                  # simulated seconds of the trial run of a rattling check
TRIAL_SUBSTEPS = 16


def rattling_bound(model: SpindleModel, op) -> float:
    """The largest unbalance (kg m) whose rotating force F = U w^2, doing its work over the
    whole gap of a support (F x 2 C_eff), the bore contact stores within the contact table's
    reach: above it an outer ring flung across its clearance could press deeper than the model
    holds. A sufficient bound (conservative: the ring is not flung at every turn); inf at
    standstill or with no gap."""
    import math

    import numpy as np

    from ..core.clearance import TABLE_REACH, contact_law, effective_clearance, support_force
    w = op.speed
    if not w * w > 0.0:                 # standstill (or a speed whose square underflows)
        return math.inf
    k, n, gc, hc, nb, series = contact_law(model)
    bound = math.inf
    for side in ('left', 'right'):
        c = effective_clearance(model, side, op.clearance, w)
        if c <= 0.0:
            continue
        c_s = c * nb if series else c
        d = np.linspace(0.0, TABLE_REACH, 65)
        f = np.array([abs(support_force(c_s + x, 0.0, c, k, n, gc, hc, nb, series)[0])
                      for x in d])
        energy = float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(d)))
        bound = min(bound, energy / (2.0 * c) / (w * w))
    return bound


def check_rattling(model: SpindleModel, op, values: dict) -> None:
    """Refuse an operating point whose unbalance could fling a loose outer ring deeper into
    its bore than the contact model reaches (the run would diverge): above the sufficient
    :func:`rattling_bound` a trial run decides, TRIAL_S of simulated time from the static
    equilibrium with the rotor model and sample rate of ``values``; if it diverges the point
    is refused, naming speed, clearance and unbalance. (A run accepted so can still diverge
    later, far from its start: it is then reset and reported, as always.)"""
    if model.unbalance <= rattling_bound(model, op):
        return
    import numpy as np

    from ..core.rotor import rotor_model
    rotor = rotor_model(values.get('rotor_model', DEFAULT_ROTOR), model)
    system = rotor.build(model, op)
    rest = rotor.equilibrium(system)
    fs = float(values['sample_rate_hz'])
    sub = rotor.substeps(system, rest, 1.0 / fs, TRIAL_SUBSTEPS)
    n = int(TRIAL_S * fs)
    out = np.empty((n, rotor.n_state))
    y = np.array(rest, dtype=float)
    status, steps = rotor.integrate(y, 1.0 / (fs * sub), n * sub, 0.0, op.speed, 0.0, system,
                                    out, sub)
    if status != 0:
        t = steps / (fs * sub)
        raise ValueError(
            f'unbalance_gmm={values["unbalance_gmm"]!r} at speed_rpm={op.speed / RPM:g} and '
            f'clearance_um={values["clearance_um"]:g}: the loose outer ring is flung into its '
            f'bore deeper than the contact model reaches (a trial run diverged after {t:.3f} '
            f's); allowed: a smaller unbalance (up to {rattling_bound(model, op) / GMM:.1f} '
            'g mm needs no trial), a smaller clearance or a lower speed')


def record_topics(text: str) -> tuple:
    """The topics of ``record_topics`` (relative names), all of them for an empty string."""
    names = tuple(t.strip().lstrip('/') for t in str(text).split(',') if t.strip())
    bad = [n for n in names if n not in RECORDABLE]
    if bad:
        raise ValueError(f'record_topics={text!r}: {", ".join(bad)} not published; allowed '
                         f'{", ".join(RECORDABLE)}')
    return names or RECORDABLE


def model_for(model: SpindleModel, values: dict) -> SpindleModel:
    """``model`` with the node's unbalance, preload and temperature scale (validated)."""
    m = with_inputs(model, unbalance_gmm=values['unbalance_gmm'], preload_n=values['preload_n'])
    s = check_range('temperature_scale', values['temperature_scale'], 0.0, 3.0, '')
    t = model.temperatures
    return replace(m, temperatures=replace(
        t, pedestal=t.pedestal * s, outer_ring=t.outer_ring * s, inner_ring=t.inner_ring * s,
        ball=t.ball * s, shaft=t.shaft * s))


def vibrometer_config(values: dict) -> VibrometerConfig:
    """The vibrometer settings of ``values`` in SI."""
    v = values
    return VibrometerConfig(
        sample_rate=float(v['sample_rate_hz']), runout=v['vibrometer.runout_um'] * UM,
        speckle=v['vibrometer.speckle_um'] * UM, harmonics=int(v['vibrometer.speckle_harmonics']),
        noise_density=v['vibrometer.noise_floor_pm_rthz'] * 1e-12,
        bandwidth=float(v['vibrometer.bandwidth_hz']),
        filter_order=int(v['vibrometer.filter_order']),
        resolution=v['vibrometer.resolution_nm'] * 1e-9, range=v['vibrometer.range_um'] * UM,
        seed=int(v['vibrometer.seed']),
        enable_runout=bool(v['vibrometer.runout_enabled']),
        enable_speckle=bool(v['vibrometer.speckle_enabled']),
        enable_noise=bool(v['vibrometer.noise_enabled']),
        enable_lowpass=bool(v['vibrometer.lowpass_enabled']),
        enable_quantization=bool(v['vibrometer.quantization_enabled']),
        enable_clipping=bool(v['vibrometer.clipping_enabled']))


@dataclass(frozen=True)
class Config:
    """The simulation's settings after validation, frozen, in SI: what travels from the node
    (or a headless run) through :class:`.pipeline.Simulation` and :class:`.integrator.Integrator`
    to the stiffness worker. Made by :func:`configure`, the one place where the parameters'
    edge units (um, rpm, g mm, rpm/s) become SI; a change makes a new one (:meth:`changed`).

    ``values`` keeps the parameters as set (ROS names, edge units, read-only): what
    /diagnostics echoes and the measuring side reads."""

    values: object                     # MappingProxyType {name: value}
    model: SpindleModel                # base model with unbalance, preload, temperature scale
    op: object                         # OperatingPoint: target speed (rad/s) and fits (m)
    acceleration: float                # rad/s^2 of a speed ramp
    sample_rate: float                 # Hz
    block: int                         # samples per published message
    start: str
    rotor_model: str
    integrator: str
    probe_station: str | None
    real_time_factor: float
    vibrometer: VibrometerConfig

    def __getitem__(self, name: str):
        """A parameter as set (edge units): ``config['speed_rpm']``."""
        return self.values[name]

    def changed(self, changes: dict, base_model: SpindleModel) -> 'Config':
        """The configuration with ``changes`` (validated parameter values) applied."""
        return configure(dict(self.values, **changes), base_model)


def configure(values: dict, base_model: SpindleModel) -> Config:
    """The frozen SI :class:`Config` of validated ``values`` (see :func:`validate`): µm, rpm,
    g mm and rpm/s converted here, once."""
    from types import MappingProxyType

    from ..core.params import OperatingPoint
    v = dict(values)
    fs = float(v['sample_rate_hz'])
    return Config(
        values=MappingProxyType(v), model=model_for(base_model, v),
        op=OperatingPoint(speed=v['speed_rpm'] * RPM, clearance=v['clearance_um'] * UM,
                          interference=v['interference_um'] * UM),
        acceleration=v['spindle_acceleration_rpm_s'] * RPM, sample_rate=fs,
        block=int(round(fs / v['publish_rate_hz'])), start=v['start'],
        rotor_model=v.get('rotor_model', DEFAULT_ROTOR), integrator=v.get('integrator', 'auto'),
        probe_station=v.get('probe_station') or None,
        real_time_factor=float(v['real_time_factor']), vibrometer=vibrometer_config(v))


def config_of(values, base_model: SpindleModel) -> Config:
    """``values`` as a :class:`Config` (a Config stays as it is; a dict of validated values is
    configured)."""
    return values if isinstance(values, Config) else configure(values, base_model)


IDEAL_VIBROMETER = {f'vibrometer.{p}_enabled': False
                    for p in ('runout', 'speckle', 'noise', 'lowpass', 'quantization',
                              'clipping')}

__all__ = ['Spec', 'SPECS', 'SPEC', 'defaults', 'validate', 'spec_for', 'BANDWIDTH_FRACTION',
           'Config', 'configure', 'config_of',
           'record_topics', 'RECORDABLE',
           'model_for', 'vibrometer_config', 'IDEAL_VIBROMETER']
