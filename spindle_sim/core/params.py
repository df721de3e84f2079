"""Model parameters: frozen dataclasses in SI units, the config loader, and one validator.

Everything inside ``spindle_sim.core`` is SI (m, N, kg, s, rad, K). Edge units (um, rpm, g mm)
appear only in :data:`INPUT_RANGES` and :func:`validate_inputs`, which the command-line tools and
the ROS node both call, so that a bad value gets the same message everywhere.
"""

from __future__ import annotations

import math
import os
import sys
from dataclasses import dataclass, fields, replace
from pathlib import Path


RPM = 2.0 * math.pi / 60.0          # rad/s per rpm
UM = 1e-6                           # m per um
GMM = 1e-6                          # kg m per g mm


@dataclass(frozen=True)
class Material:
    name: str
    E: float          # Young's modulus, Pa
    nu: float         # Poisson's ratio
    rho: float        # density, kg/m^3
    alpha: float      # thermal expansion coefficient, 1/K


@dataclass(frozen=True)
class Bearing:
    """Angular-contact ball bearing geometry (one row)."""

    name: str
    bore_d: float             # d, m
    outer_D: float            # D, m
    width_B: float            # m
    n_balls: int              # Z
    ball_d: float             # Dw, m
    pitch_d: float            # dm, m
    f_i: float                # inner groove curvature ratio r_i / Dw
    f_o: float                # outer groove curvature ratio r_o / Dw
    contact_angle: float      # nominal (free, unmounted) contact angle alpha_0, rad

    @property
    def total_curvature(self) -> float:
        """B = f_i + f_o - 1."""
        return self.f_i + self.f_o - 1.0

    @property
    def inner_groove_d(self) -> float:
        """d_i: inner raceway groove (bottom) diameter, m."""
        return self.pitch_d - self.ball_d

    @property
    def outer_groove_d(self) -> float:
        """d_e: outer raceway groove (bottom) diameter, m."""
        return self.pitch_d + self.ball_d

    @property
    def design_clearance(self) -> float:
        """Diametral clearance zeta of Eq. (13) that gives the nominal angle unmounted, m."""
        return 2.0 * self.total_curvature * self.ball_d * (1.0 - math.cos(self.contact_angle))


@dataclass(frozen=True)
class Temperatures:
    """Temperature rises (K) at ``reference_speed``; scaled as (n / n_ref)^exponent."""

    reference_speed: float    # rad/s
    exponent: float
    pedestal: float
    outer_ring: float
    inner_ring: float
    ball: float
    shaft: float

    def at(self, speed: float) -> 'Temperatures':
        """The rises at ``speed`` (rad/s), as a Temperatures whose scale no longer matters."""
        s = (abs(speed) / self.reference_speed) ** self.exponent if speed else 0.0
        return replace(self, pedestal=self.pedestal * s, outer_ring=self.outer_ring * s,
                       inner_ring=self.inner_ring * s, ball=self.ball * s, shaft=self.shaft * s,
                       exponent=0.0)


@dataclass(frozen=True)
class SpindleModel:
    """All physical data of the spindle, SI. Built by :func:`load_model` from config/."""

    ring_material: Material
    ball_material: Material
    shaft_material: Material
    pedestal_material: Material
    front: Bearing                    # left support of Eq. (19)
    rear: Bearing                     # right support
    bearings_per_support: int
    combination: str                  # 'parallel' or 'paper' (Eqs. 6 and 18)
    gyroscopic_moment: str            # 'magnitude' or 'signed' (Eq. 16, notes point 7)
    rotor_mass: float                 # kg
    outer_ring_mass_left: float       # kg
    outer_ring_mass_right: float      # kg
    rotor_load_share_left: float      # fraction of rotor weight on the left support
    unbalance: float                  # kg m
    preload: float                    # N
    gravity: float                    # m/s^2
    shaft_length: float               # L_s, m
    pedestal_length: float            # L_p, m
    contact_exponent: float           # n of Eq. (3)
    contact_k: float                  # k of Eq. (3), N/(rad m^n)
    inner_loss_factor: float          # eta: C_r = eta K_r / omega
    outer_beta: float                 # beta_b: C_b = beta_b K_b, s
    temperatures: Temperatures
    unbalance_phase: float = 0.0      # rad: the unbalance's angle ahead of the shaft reference
    fits: 'Fits | None' = None        # the bearing fits of a rig's model file (ISO 286 classes)

    def support_load(self, side: str) -> float:
        """Static radial load (N) the pedestal contact of one side carries under gravity.

        The rotor's share plus the outer ring's own weight (gravity acts on every mass).
        """
        share = self.rotor_load_share_left if side == 'left' else 1.0 - self.rotor_load_share_left
        ring = self.outer_ring_mass_left if side == 'left' else self.outer_ring_mass_right
        return (share * self.rotor_mass + ring) * self.gravity

    def rotor_load(self, side: str) -> float:
        """Static radial load (N) the inner rings of one side carry: the rotor's share."""
        share = self.rotor_load_share_left if side == 'left' else 1.0 - self.rotor_load_share_left
        return share * self.rotor_mass * self.gravity

    def bearing(self, side: str) -> Bearing:
        return self.front if side == 'left' else self.rear

    def load_per_bearing(self, support_load: float) -> float:
        """Share of a support's load that one of its bearings carries (Eqs. 6, 18).

        'parallel': the bearings share it; 'paper' (K = k^2/2k, springs in series): each carries
        all of it.
        """
        if self.combination == 'parallel':
            return support_load / self.bearings_per_support
        return support_load

    def combine(self, k_bearing: float) -> float:
        """Support stiffness from one bearing's stiffness (Eqs. 6 and 18, made explicit)."""
        if self.combination == 'parallel':
            return self.bearings_per_support * k_bearing
        return k_bearing ** 2 / (self.bearings_per_support * k_bearing)   # as printed: k / 2


@dataclass(frozen=True)
class Tolerance:
    """One fit of a bearing ring (ISO 286): the hole's and the shaft's deviations from the
    nominal diameter, m. For the shaft seat the ring bore is the hole; for the bore seat the
    pedestal bore is the hole and the ring's outside diameter the shaft."""

    seat: str                 # 'shaft' (inner ring on the shaft) or 'bore' (outer ring in it)
    diameter: float           # nominal, m
    fit: str                  # the classes as written, e.g. 'H6/h5'
    hole: tuple               # (lower, upper) deviation, m
    shaft: tuple              # (lower, upper) deviation, m

    @property
    def diametral_gap(self) -> tuple:
        """(min, max) hole minus shaft, m: a negative gap is an interference."""
        return (self.hole[0] - self.shaft[1], self.hole[1] - self.shaft[0])


@dataclass(frozen=True)
class BearingFits:
    """The two fits of one bearing position, and what they allow."""

    bearing: str
    shaft: Tolerance
    bore: Tolerance

    @property
    def clearance_range(self) -> tuple:
        """(min, max) radial clearance C_0 ring-to-bore the classes allow, m (negative: an
        interference, which the clearance model does not cover)."""
        lo, hi = self.bore.diametral_gap
        return (0.5 * lo, 0.5 * hi)

    @property
    def interference_range(self) -> tuple:
        """(min, max) diametral interference Delta I of the inner ring on the shaft, m
        (negative: a clearance)."""
        lo, hi = self.shaft.diametral_gap
        return (-hi, -lo)


@dataclass(frozen=True)
class Fits:
    """A rig's bearing fits: the nominal values the commands use when no flag gives them
    (None: not given) and the tolerance classes per bearing position."""

    clearance: float | None           # radial C_0, m
    interference: float | None        # diametral Delta I, m
    bearings: tuple                   # of BearingFits

    def _hull(self, name):
        rs = [getattr(b, name) for b in self.bearings]
        return (min(r[0] for r in rs), max(r[1] for r in rs)) if rs else None

    @property
    def clearance_range(self) -> tuple | None:
        """(min, max) radial clearance over the bearing positions (the model has one C_0 for
        both: the value it fits is an effective one, anywhere in the hull), m."""
        return self._hull('clearance_range')

    @property
    def interference_range(self) -> tuple | None:
        return self._hull('interference_range')


@dataclass(frozen=True)
class OperatingPoint:
    """Speed and fits, SI: what the user changes. Built by :func:`validate_inputs`."""

    speed: float          # rad/s
    clearance: float      # C_0 of Eq. (1)/(2): radial gap ring-to-bore when concentric, m
    interference: float   # Delta I, inner ring on shaft, m

    @property
    def speed_rpm(self) -> float:
        return self.speed / RPM


# --- inputs at the edges -------------------------------------------------------------------------
# name -> (low, high, unit, description). The ROS node builds its ParameterDescriptors from this.
INPUT_RANGES = {
    'speed_rpm': (0.0, 24000.0, 'rpm', 'spindle speed'),
    'clearance_um': (0.0, 30.0, 'um', 'outer-ring to pedestal-bore clearance fit C_0'),
    'interference_um': (0.0, 30.0, 'um', 'inner-ring to shaft interference fit Delta I'),
    'unbalance_gmm': (0.0, 2000.0, 'g mm', 'rotor unbalance f'),
    'preload_n': (10.0, 5000.0, 'N', 'axial bearing preload F_a'),
}


# --- defaults, one table ------------------------------------------------------------------------
@dataclass(frozen=True)
class Default:
    """One default of an input, in its edge unit: the node's (its ROS parameter, repeated in
    config/spindle_sim.yaml; None: the node has no such input) and the ``spindle-sim``
    commands' (None: the same as the node's), with ``why`` where they differ."""

    node: object
    cli: object = None
    why: str = ''

    @property
    def command(self):
        """The commands' default."""
        return self.node if self.cli is None else self.cli


# Read by the node's parameter specs (:data:`spindle_sim.engine.settings.SPECS`, hence its
# ParameterDescriptors) and by the command line's flags (:mod:`spindle_sim.cli.flags`), nowhere
# else. Unbalance and preload: a model file (--config, model_config) replaces both sides'
# (:func:`spindle_sim.engine.settings.model_defaults`); clearance and interference: a model file's
# ``fits`` replace the commands' (``resolve_fits``).
DEFAULTS = {
    'speed_rpm': Default(
        6000.0, 10000.0,
        "the commands analyse the paper's operating point of Figs. 12-14 (10000 rpm, C_0 4 um, "
        'Delta I 10 um), so that their first numbers compare with its figures; the node streams '
        'a live spindle at an everyday speed, where the flexible rotor runs in real time at 100 '
        "kHz with the exponential integrator's longer 20 us step (MODEL.md: taken at 3000 and "
        "8000 rpm with the node's fits, refused at 10000 rpm)"),
    'clearance_um': Default(4.0),
    'interference_um': Default(
        2.0, 10.0,
        "the paper's Fig. 12-14 point for the commands (10 um); a light fit for the node (2 um, "
        "the low end of Fig. 6's 2-20 um)"),
    'unbalance_gmm': Default(20.0),             # = config/spindle_model.yaml
    'preload_n': Default(450.0),                # = config/spindle_model.yaml
    'rig_clearance_um': Default(
        None, 6.0, "fig22 and campbell use the test rig's fits (paper Sec. 4: C_0 6 um, "
        'Delta I 10 um); the node has no rig command'),
    'rig_interference_um': Default(None, 10.0, "the test rig's (paper Sec. 4)"),
    'step_s': Default(1e-5),                    # the node: sample_rate_hz = 1 / step_s
    'duration_s': Default(None, 1.0, 'the node runs until stopped'),
    'transient_s': Default(None, 0.2, 'the node analyses no transient: it streams'),
    'start': Default('equilibrium'),
    'integrator': Default('auto'),
    'rotor_model': Default('flexible'),         # the node, simulate, spectrum, orbit
    'sweep_rotor_model': Default(
        None, 'lumped',
        'the paper-figure analyses (poincare, bifurcation, fitmap, fit-design, figures) and the '
        "core's analyses and rotor_model() default to the paper's own 6-DOF model, whose "
        'numbers they compare with; the vibrometer paths (node, simulate, spectrum, orbit) to '
        'the flexible rotor seen at the shaft end, as the rig was measured'),
}


def _shown(value) -> str:
    """A value for an error message: plain Python numbers (never ``np.float64(...)``)."""
    if isinstance(value, bool):
        return repr(value)
    if isinstance(value, int) or type(value).__name__.startswith(('int', 'uint')):
        try:
            return str(int(value))
        except (TypeError, ValueError):
            pass
    if isinstance(value, float) or hasattr(value, 'dtype'):
        try:
            return repr(float(value))
        except (TypeError, ValueError):
            pass
    return repr(value)


def check_range(name: str, value, low: float | None = None, high: float | None = None,
                unit: str | None = None) -> float:
    """Return ``value`` as float or raise ValueError naming it, its value and its range.

    NaN and +-inf are refused whatever the range.
    """
    if name in INPUT_RANGES:
        lo, hi, u, _ = INPUT_RANGES[name]
        low = lo if low is None else low
        high = hi if high is None else high
        unit = u if unit is None else unit
    rng = (f'{-math.inf if low is None else low:g} to {math.inf if high is None else high:g} '
           f'{unit or ""}').rstrip()
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f'{name}={_shown(value)} is not a number; allowed range {rng}') from None
    if not math.isfinite(v) or (low is not None and v < low) or (high is not None and v > high):
        raise ValueError(f'{name}={_shown(value)} is outside the allowed range {rng}')
    return v


class ClearanceClosedError(ValueError):
    """The thermal growth at a speed closes a clearance fit below zero (the clearance-fit model
    covers C >= 0 only). Raised by :func:`spindle_sim.core.clearance.effective_clearance` with
    SI values: ``clearance`` (m, the fit C_0), ``speed`` (rad/s) and ``effective`` (m, what it
    closes to); the message (this validation layer's, like :func:`check_range`'s) names the
    parameter as the user gives it, in um and rpm."""

    def __init__(self, clearance: float, speed: float, effective: float):
        self.clearance, self.speed, self.effective = clearance, speed, effective
        super().__init__(
            f'clearance_um={clearance / UM:g} at speed {speed / RPM:g} rpm closes to '
            f'{effective / UM:.3f} um under thermal growth: the clearance-fit model covers '
            'C >= 0 only; raise clearance_um or lower the outer-ring temperature rise')

    def __reduce__(self):                   # pickled (a Dask worker's) with its SI values
        return type(self), (self.clearance, self.speed, self.effective)


# name -> (low, high, unit) of the run settings (simulated time and RK4 step).
RUN_RANGES = {
    'duration_s': (1e-6, 3600.0, 's'),
    'step_s': (1e-6, 1e-3, 's'),         # = sample_rate_hz 1000 to 1e6 Hz (the engine's)
}


def validate_run(duration_s, transient_s=None, step_s=1e-5, speed_rpm=None) -> float:
    """The one check of a run's time settings; returns the transient (s) to discard.

    ``duration_s`` and ``step_s`` within :data:`RUN_RANGES` (finite; the step no longer than the
    run); ``transient_s`` in [0, duration_s), default min(0.2 s, half the duration). With
    ``speed_rpm`` (the run is analysed) at least two revolutions must remain after the transient
    (0.5X needs them). Raises ValueError naming the parameter, its value and the allowed range.
    """
    d = check_range('duration_s', duration_s, *RUN_RANGES['duration_s'])
    dt = check_range('step_s', step_s, *RUN_RANGES['step_s'])
    if dt > d:
        raise ValueError(f'step_s={dt!r} is outside the allowed range {RUN_RANGES["step_s"][0]:g} '
                         f'to duration_s={d:g} s')
    if transient_s is None:
        t = min(0.2, 0.5 * d)
    else:
        t = check_range('transient_s', transient_s, 0.0, d, 's')
        if t >= d:
            raise ValueError(f'transient_s={t!r} is outside the allowed range 0 to below '
                             f'duration_s={d:g} s')
    if speed_rpm is not None:
        n = check_range('speed_rpm', speed_rpm)
        need = 2 * 60.0 / n if n > 0 else 0.0       # 0.5X: two revolutions
        if d - t < need:
            raise ValueError(f'duration_s={d:g} with transient_s={t:g} leaves {d - t:g} s to '
                             f'analyse: at {n:g} rpm at least {need:g} s (two revolutions, for '
                             '0.5X) are needed')
    return t


def validate_inputs(speed_rpm, clearance_um, interference_um) -> OperatingPoint:
    """The one validator of user inputs (CLI and node): edge units in, SI OperatingPoint out."""
    n = check_range('speed_rpm', speed_rpm)
    c = check_range('clearance_um', clearance_um)
    i = check_range('interference_um', interference_um)
    return OperatingPoint(speed=n * RPM, clearance=c * UM, interference=i * UM)


def with_inputs(model: SpindleModel, unbalance_gmm=None, preload_n=None) -> SpindleModel:
    """A copy of ``model`` with edge-unit overrides, validated."""
    changes = {}
    if unbalance_gmm is not None:
        changes['unbalance'] = check_range('unbalance_gmm', unbalance_gmm) * GMM
    if preload_n is not None:
        changes['preload'] = check_range('preload_n', preload_n)
    return replace(model, **changes) if changes else model


# --- loading config/ ----------------------------------------------------------------------------
def config_dir() -> Path:
    """Find config/: $SPINDLE_SIM_CONFIG, the source checkout, or <prefix>/share/spindle_sim."""
    here = Path(__file__).resolve()
    candidates = []
    if os.environ.get('SPINDLE_SIM_CONFIG'):
        candidates.append(Path(os.environ['SPINDLE_SIM_CONFIG']))
    candidates.append(here.parents[2] / 'config')                       # source checkout
    # installed: <prefix>/lib/pythonX.Y/site-packages/spindle_sim/core/params.py
    if len(here.parents) > 5:
        candidates.append(here.parents[5] / 'share' / 'spindle_sim' / 'config')
    candidates.append(Path(sys.prefix) / 'share' / 'spindle_sim' / 'config')
    for c in candidates:
        if (c / 'spindle_model.yaml').is_file():
            return c
    raise FileNotFoundError('spindle_model.yaml not found in: ' + ', '.join(map(str, candidates)))


def _material(name: str, d: dict) -> Material:
    return Material(name=name, E=float(d['E']), nu=float(d['nu']), rho=float(d['rho']),
                    alpha=float(d['alpha']))


def _bearing(name: str, d: dict) -> Bearing:
    return Bearing(name=name, bore_d=float(d['bore_d']), outer_D=float(d['outer_D']),
                   width_B=float(d['width_B']), n_balls=int(d['n_balls']),
                   ball_d=float(d['ball_d']), pitch_d=float(d['pitch_d']), f_i=float(d['f_i']),
                   f_o=float(d['f_o']), contact_angle=math.radians(float(d['contact_angle_deg'])))


def load_model(path: str | os.PathLike | None = None) -> SpindleModel:
    """Read spindle_model.yaml (default: the packaged config) into a validated SpindleModel.

    OSError for a missing file; ValueError naming the file for bad YAML or a missing entry.
    """
    import yaml                       # here, so that importing the validators stays cheap
    path = Path(path) if path else config_dir() / 'spindle_model.yaml'
    with open(path, encoding='utf-8') as f:
        try:
            cfg = yaml.safe_load(f)
        except yaml.YAMLError as e:
            raise ValueError(f'{path}: not valid YAML: {" ".join(str(e).split())}') from None
    try:
        model = _model(cfg)
    except (KeyError, TypeError, AttributeError, ValueError) as e:
        raise ValueError(f'{path}: missing or malformed entry {e}') from None
    validate_model(model)
    return model


def _model(cfg: dict) -> SpindleModel:
    mats = {k: _material(k, v) for k, v in cfg['materials'].items()}
    brgs = {k: _bearing(k, v) for k, v in cfg['bearings'].items()}
    s, t = cfg['spindle'], cfg['temperatures']
    return SpindleModel(
        ring_material=mats[s['ring_material']], ball_material=mats[s['ball_material']],
        shaft_material=mats[s['shaft_material']], pedestal_material=mats[s['pedestal_material']],
        front=brgs[s['front_bearing']], rear=brgs[s['rear_bearing']],
        bearings_per_support=int(s['bearings_per_support']), combination=s['combination'],
        gyroscopic_moment=s['gyroscopic_moment'],
        rotor_mass=float(s['rotor_mass']), outer_ring_mass_left=float(s['outer_ring_mass_left']),
        outer_ring_mass_right=float(s['outer_ring_mass_right']),
        rotor_load_share_left=float(s['rotor_load_share_left']),
        unbalance=float(s['unbalance']), preload=float(s['preload']),
        gravity=float(s['gravity']), shaft_length=float(s['shaft_length_Ls']),
        pedestal_length=float(s['pedestal_length_Lp']),
        contact_exponent=float(cfg['clearance_contact']['exponent']),
        contact_k=float(cfg['clearance_contact']['k_line']),
        inner_loss_factor=float(cfg['damping']['inner_loss_factor']),
        outer_beta=float(cfg['damping']['outer_beta']),
        temperatures=Temperatures(
            reference_speed=float(t['reference_speed_rpm']) * RPM,
            exponent=float(t['exponent']), pedestal=float(t['pedestal']),
            outer_ring=float(t['outer_ring']), inner_ring=float(t['inner_ring']),
            ball=float(t['ball']), shaft=float(t['shaft'])),
        unbalance_phase=math.radians(float(s.get('unbalance_phase_deg', 0.0))),
        fits=_fits(cfg['fits'], list(brgs)) if cfg.get('fits') is not None else None,
    )


def _deviation(where: str, v) -> tuple:
    if not (isinstance(v, (list, tuple)) and len(v) == 2):
        raise ValueError(f'{where}={v!r}: give [lower, upper] in um')
    lo, hi = (check_range(where, x, -1000.0, 1000.0, 'um') for x in v)
    if lo > hi:
        raise ValueError(f'{where}={v!r}: the lower deviation is above the upper')
    return (lo * UM, hi * UM)


def _fits(d: dict, bearings: list) -> Fits:
    """The ``fits`` section: nominal ``clearance_um`` / ``interference_um`` and per bearing
    ``shaft`` / ``bore`` seats with ``diameter_mm``, ``fit`` and the ISO 286 deviations (um) of
    ``hole_um`` and ``shaft_um``; ``derived`` (the min / max the classes allow), when written,
    must agree with what the deviations give."""
    out = []
    for name, b in (d.get('bearings') or {}).items():
        if name not in bearings:
            raise ValueError(f'fits.bearings.{name}: no such bearing (allowed '
                             f'{", ".join(bearings)})')
        seats = {}
        for seat in ('shaft', 'bore'):
            t = b[seat]
            w = f'fits.bearings.{name}.{seat}'
            seats[seat] = Tolerance(seat, check_range(f'{w}.diameter_mm', t['diameter_mm'], 1.0,
                                                      2000.0, 'mm') * 1e-3, str(t['fit']),
                                    _deviation(f'{w}.hole_um', t['hole_um']),
                                    _deviation(f'{w}.shaft_um', t['shaft_um']))
        bf = BearingFits(name, seats['shaft'], seats['bore'])
        for key, got in (('clearance_um', bf.clearance_range),
                         ('interference_um', bf.interference_range)):
            written = (b.get('derived') or {}).get(key)
            if written is not None and any(abs(float(w) - g / UM) > 1e-6
                                           for w, g in zip(written, got)):
                raise ValueError(f'fits.bearings.{name}.derived.{key}={written!r}: the '
                                 f'deviations give [{got[0] / UM:g}, {got[1] / UM:g}]')
        out.append(bf)
    c, i = d.get('clearance_um'), d.get('interference_um')
    return Fits(None if c is None else check_range('fits.clearance_um', c, *INPUT_RANGES[
                    'clearance_um'][:2], 'um') * UM,
                None if i is None else check_range('fits.interference_um', i, *INPUT_RANGES[
                    'interference_um'][:2], 'um') * UM, tuple(out))


_POSITIVE = ('rotor_mass', 'outer_ring_mass_left', 'outer_ring_mass_right', 'preload', 'gravity',
             'shaft_length', 'pedestal_length', 'contact_exponent', 'contact_k',
             'inner_loss_factor', 'outer_beta')


def validate_model(model: SpindleModel) -> None:
    """Raise ValueError naming the first physically impossible field of ``model``."""
    for f in _POSITIVE:
        check_range(f, getattr(model, f), 0.0, math.inf)
        if getattr(model, f) == 0.0 and f not in ('inner_loss_factor', 'outer_beta'):
            raise ValueError(f'{f}=0 must be positive')
    check_range('unbalance', model.unbalance, 0.0, math.inf, 'kg m')
    check_range('rotor_load_share_left', model.rotor_load_share_left, 0.0, 1.0)
    if model.combination not in ('parallel', 'paper'):
        raise ValueError(f"combination={model.combination!r}: allowed 'parallel' or 'paper'")
    if model.gyroscopic_moment not in ('magnitude', 'signed'):
        raise ValueError(f'gyroscopic_moment={model.gyroscopic_moment!r}: allowed '
                         "'magnitude' or 'signed'")
    if model.bearings_per_support < 1:
        raise ValueError(f'bearings_per_support={model.bearings_per_support}: allowed >= 1')
    for b in (model.front, model.rear):
        for f in fields(Bearing):
            v = getattr(b, f.name)
            if f.name != 'name' and not (isinstance(v, (int, float)) and v > 0):
                raise ValueError(f'bearing {b.name}: {f.name}={v!r} must be positive')
        if not b.ball_d < b.pitch_d - b.bore_d + b.ball_d:
            raise ValueError(f'bearing {b.name}: pitch_d={b.pitch_d} too small for its balls')
        if not (0.5 < b.f_i < 0.6 and 0.5 < b.f_o < 0.6):
            raise ValueError(f'bearing {b.name}: f_i={b.f_i}, f_o={b.f_o}: allowed 0.5 to 0.6')
    for m in (model.ring_material, model.ball_material, model.shaft_material,
              model.pedestal_material):
        check_range(f'{m.name}.nu', m.nu, 0.0, 0.5)
