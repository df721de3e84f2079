"""Scenarios: a YAML timeline of what happens to the spindle, validated, then played by the engine.

A scenario file (``config/scenarios/*.yaml``; docs/scenarios.md is the user's guide)::

    name: outer-race-defect            # required: names the scenario in /diagnostics
    description: ...                   # optional
    duration_s: 20.0                   # required: what ``simulate --scenario`` runs
    parameters:                        # optional: the node's parameters at the start
      speed_rpm: 12000.0
    steps:                             # in time order
      - at_s: 5.0
        defect: {bearing: 7009C, location: outer, depth_um: 5.0, width_mm: 1.0}

Step kinds (one per step, besides ``at_s``):

================  ===========================================================================
``speed``         ``to_rpm``, optional ``rate_rpm_s`` (run-up, coast-down; a dwell is the time
                  to the next step)
``unbalance``     ``to_gmm`` or ``add_gmm`` (a balancing mass lost or added: the magnitude; the
                  phase stays the model's)
``set``           any parameter that changes while running, by its name (``clearance_um: 6.0``)
``drift``         ``parameter``, ``rate_per_h`` (its unit per hour), ``duration_s`` or ``to``:
                  fretting clearance growth, interference relaxing; the value is updated every
                  :data:`DRIFT_UPDATE_S` (the fits then ramp as any change does)
``defect``        ``bearing`` (7009C / 7008C / front / rear), ``location`` (outer, inner, ball,
                  cage), ``depth_um``, ``width_mm`` (default 1), ``angle_deg``, ``slip_percent``
                  (default 1), ``seed``, optional ``duration_s`` (else it stays)
================  ===========================================================================

Validation happens before the run, all of it: the YAML (a syntax error names its line), the
keys, each value's type, and then the whole timeline in order through the node's own validator
(:func:`.settings.validate`, the one the parameters go through, with the speed before the step
as ``speed_now_rpm``) and the defect checks of :func:`..core.bearing_faults.make_defect`. Every
error is a :class:`ScenarioError` naming the file, the line and the field
(``run.yaml:12: steps[2].speed.to_rpm: speed_rpm=30000.0 is outside ...``).

Playing: the scenario's clock is the simulation's. A step at ``at_s`` takes effect at the first
block boundary at or after it (``publish_rate_hz``: every 10 ms by default), where
:class:`ScenarioPlayer` hands its changes to the integrator; the integrator cuts its chunks at
these boundaries, so the node and ``simulate --scenario`` play the same samples. Each action is
published when it takes effect, stamped with that boundary's time, on ``scenario/events``
(ground truth; :func:`event_message`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..core import bearing_faults as bf
from ..core.params import check_range
from . import settings as S

KINDS = ('speed', 'unbalance', 'set', 'drift', 'defect')
TOP_KEYS = ('name', 'description', 'duration_s', 'parameters', 'steps')
DRIFT_UPDATE_S = 0.5
DRIFTABLE = ('clearance_um', 'interference_um', 'preload_n', 'temperature_scale',
             'unbalance_gmm')
DEFECT_KEYS = ('bearing', 'location', 'depth_um', 'width_mm', 'angle_deg', 'slip_percent',
               'seed', 'duration_s')
KIND_KEYS = {'speed': ('to_rpm', 'rate_rpm_s'), 'unbalance': ('to_gmm', 'add_gmm'),
             'drift': ('parameter', 'rate_per_h', 'duration_s', 'to'), 'defect': DEFECT_KEYS}


class ScenarioError(ValueError):
    """An invalid scenario: ``file:line: field: reason``."""


@dataclass(frozen=True)
class Action:
    """One thing that happens at one time: parameter changes and/or a defect on or off."""

    time: float                     # s, as scheduled
    step: int                       # index of its step in the file (0-based)
    kind: str                       # speed, unbalance, set, drift, defect, defect_end
    text: str                       # one line for people
    changes: dict = field(default_factory=dict)      # parameter name -> value
    defect: bf.Defect | None = None                  # switched on (kind 'defect')
    defect_id: int = -1                              # the defect switched on / off
    fields: tuple = ()                               # (key, value) for the ground truth


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    path: str
    duration_s: float
    parameters: dict                # the node's parameters at the start
    actions: tuple                  # Action, in time order
    n_steps: int


# --- YAML with line numbers ---------------------------------------------------------------
class _Lined:
    """A parsed YAML value with the line (1-based) of every mapping key and sequence item."""

    def __init__(self, path: str):
        self.path = path

    def load(self, text: str):
        import yaml
        loader = yaml.SafeLoader(text)
        try:
            node = loader.get_single_node()
        except yaml.YAMLError as e:
            mark = getattr(e, 'problem_mark', None)
            line = mark.line + 1 if mark is not None else 1
            raise ScenarioError(f'{self.path}:{line}: not valid YAML: '
                                f'{getattr(e, "problem", None) or e}') from None
        finally:
            loader.dispose()
        if node is None:
            raise ScenarioError(f'{self.path}:1: empty file; a scenario needs name, duration_s '
                                'and steps')
        return self._value(loader, node)

    def _value(self, loader, node):
        import yaml
        if isinstance(node, yaml.MappingNode):
            out = LinedDict()
            for k, v in node.value:
                key = loader.construct_object(k) if isinstance(k, yaml.ScalarNode) else None
                if not isinstance(key, str):
                    raise ScenarioError(f'{self.path}:{k.start_mark.line + 1}: keys must be '
                                        'names')
                if key in out:
                    raise ScenarioError(f'{self.path}:{k.start_mark.line + 1}: {key}: given '
                                        'twice')
                out[key] = self._value(loader, v)
                out.lines[key] = k.start_mark.line + 1
            out.line = node.start_mark.line + 1
            return out
        if isinstance(node, yaml.SequenceNode):
            out = LinedList(self._value(loader, v) for v in node.value)
            out.lines = [v.start_mark.line + 1 for v in node.value]
            out.line = node.start_mark.line + 1
            return out
        return loader.construct_object(node)


class LinedDict(dict):
    line = 1

    def __init__(self, *a):
        super().__init__(*a)
        self.lines = {}


class LinedList(list):
    line = 1
    lines: list = []


# --- validation -----------------------------------------------------------------------------
class _Checker:
    def __init__(self, path: str):
        self.path = path

    def fail(self, line: int, where: str, why: str):
        raise ScenarioError(f'{self.path}:{line}: {where}: {why}')

    def mapping(self, value, line, where):
        if not isinstance(value, dict):
            self.fail(line, where, f'must be a mapping (key: value), got {value!r}')
        return value

    def keys(self, d, allowed, where):
        for k in d:
            if k not in allowed:
                self.fail(d.lines.get(k, d.line), f'{where}.{k}' if where else k,
                          f'unknown key; allowed {", ".join(allowed)}')

    def number(self, d, key, where, low=None, high=None, unit=''):
        v = d[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            self.fail(d.lines[key], f'{where}.{key}', f'{v!r} is not a number')
        try:
            return check_range(key, v, low, high, unit)
        except ValueError as e:
            self.fail(d.lines[key], f'{where}.{key}', str(e))

    def param_value(self, name, value, line, where):
        """A parameter's value with the ROS type rules (a double takes an int, nothing else
        converts)."""
        spec = S.SPEC.get(name)
        if spec is None:
            self.fail(line, where, f'{name}: not a parameter of spindle_sim')
        if spec.read_only:
            self.fail(line, where, f'{name} is read-only: give it to the node (--ros-args -p) '
                                   'or to the command line, not to a scenario')
        if spec.group == 'recording' or name == 'scenario_file':
            self.fail(line, where, f'{name} cannot be set by a scenario')
        if spec.group == 'block' and where.startswith('steps'):
            self.fail(line, where, f'{name} sets the block boundaries the steps are timed by: '
                                   'give it under parameters')
        kind = spec.kind
        ok = {'double': isinstance(value, (int, float)) and not isinstance(value, bool),
              'integer': isinstance(value, int) and not isinstance(value, bool),
              'bool': isinstance(value, bool), 'string': isinstance(value, str)}[kind]
        if not ok:
            self.fail(line, where, f'{name}={value!r}: a {kind} parameter')
        return float(value) if kind == 'double' else value


def load_scenario(path, model, values: dict) -> Scenario:
    """Parse and validate the scenario file ``path`` for the node's ``values`` (the parameters
    before the scenario's own) and ``model``: a :class:`Scenario`, or :class:`ScenarioError`."""
    p = str(path)
    try:
        with open(p, encoding='utf-8') as f:
            text = f.read()
    except OSError as e:
        raise ScenarioError(f'{p}: cannot read the scenario: {e.strerror or e}') from None
    return parse_scenario(text, model, values, p)


def parse_scenario(text: str, model, values: dict, path: str = '<scenario>') -> Scenario:
    """:func:`load_scenario` from the text of a file."""
    doc = _Lined(path).load(text)
    c = _Checker(path)
    c.mapping(doc, 1, 'scenario')
    c.keys(doc, TOP_KEYS, '')
    for k in ('name', 'duration_s', 'steps'):
        if k not in doc:
            c.fail(doc.line, k, 'missing (a scenario needs name, duration_s and steps)')
    name = doc['name']
    if not isinstance(name, str) or not name.strip():
        c.fail(doc.lines['name'], 'name', f'{name!r} must be a non-empty text')
    desc = doc.get('description', '')
    duration = c.number(doc, 'duration_s', 'scenario', 1e-3, 3600.0, 's')
    v = dict(values)
    params = {}
    if 'parameters' in doc:
        pd = c.mapping(doc['parameters'], doc.lines['parameters'], 'parameters')
        flat = _flatten(pd)
        for key, (val, line) in flat.items():
            params[key] = c.param_value(key, val, line, f'parameters.{key}')
        v.update(params)
        try:
            S.validate(v, list(v), model)
        except ValueError as e:
            line = next((flat[k][1] for k in flat if k in str(e)), pd.line)
            c.fail(line, 'parameters', str(e))
    start = Action(0.0, -1, 'start', 'start: ' + ', '.join(
        f'{k} {v[k]:g}' for k in ('speed_rpm', 'clearance_um', 'interference_um',
                                  'unbalance_gmm', 'preload_n')),
        fields=tuple((k, v[k]) for k in ('speed_rpm', 'spindle_acceleration_rpm_s',
                                         'clearance_um', 'interference_um', 'unbalance_gmm',
                                         'preload_n', 'temperature_scale', 'rotor_model')))
    steps = doc['steps']
    if not isinstance(steps, list):
        c.fail(doc.lines['steps'], 'steps', 'must be a list of steps (- at_s: ...)')
    actions = []
    last_t = 0.0
    defect_id = 0
    ends = []                          # (time, Action) of defects that end
    for i, step in enumerate(steps):
        where = f'steps[{i}]'
        line = steps.lines[i]
        c.mapping(step, line, where)
        if 'at_s' not in step:
            c.fail(line, where, 'at_s missing (when the step happens, s)')
        t = c.number(step, 'at_s', where, 0.0, duration, 's (0 to duration_s)')
        if t < last_t:
            c.fail(step.lines['at_s'], f'{where}.at_s', f'{t:g} s is before the previous step '
                   f'({last_t:g} s): steps go in time order')
        last_t = t
        kinds = [k for k in step if k != 'at_s']
        if len(kinds) != 1 or kinds[0] not in KINDS:
            c.fail(line, where, f'one of {", ".join(KINDS)} besides at_s, got '
                   f'{", ".join(kinds) or "nothing"}')
        kind = kinds[0]
        kl = step.lines[kind]
        body = c.mapping(step[kind], kl, f'{where}.{kind}')
        if kind in KIND_KEYS:
            c.keys(body, KIND_KEYS[kind], f'{where}.{kind}')
        w = f'{where}.{kind}'
        # the ends of defects that are due before this step
        while ends and ends[0][0] <= t:
            actions.append(ends.pop(0)[1])
        if kind == 'speed':
            if 'to_rpm' not in body:
                c.fail(kl, w, 'to_rpm missing')
            ch = {'speed_rpm': c.number(body, 'to_rpm', w)}
            if 'rate_rpm_s' in body:
                spec = S.SPEC['spindle_acceleration_rpm_s']
                ch['spindle_acceleration_rpm_s'] = c.number(body, 'rate_rpm_s', w, spec.low,
                                                            spec.high, spec.unit)
            text = (f'speed to {ch["speed_rpm"]:g} rpm at '
                    f'{ch.get("spindle_acceleration_rpm_s", v["spindle_acceleration_rpm_s"]):g}'
                    ' rpm/s')
            actions.append(_checked(c, v, model, Action(t, i, kind, text, ch), body, w))
        elif kind == 'unbalance':
            if ('to_gmm' in body) == ('add_gmm' in body):
                c.fail(kl, w, 'give one of to_gmm, add_gmm')
            if 'to_gmm' in body:
                new = c.number(body, 'to_gmm', w)
            else:
                new = v['unbalance_gmm'] + c.number(body, 'add_gmm', w, -2000.0, 2000.0, 'g mm')
            text = f'unbalance {v["unbalance_gmm"]:g} -> {new:g} g mm'
            actions.append(_checked(c, v, model, Action(t, i, kind, text,
                                                        {'unbalance_gmm': new}), body, w))
        elif kind == 'set':
            ch = {}
            for key, (val, ln) in _flatten(body).items():
                ch[key] = c.param_value(key, val, ln, f'{w}.{key}')
            if not ch:
                c.fail(kl, w, 'no parameter given')
            text = 'set ' + ', '.join(f'{k}={x}' for k, x in ch.items())
            actions.append(_checked(c, v, model, Action(t, i, kind, text, ch), body, w))
        elif kind == 'drift':
            actions += _drift(c, v, model, t, i, body, w, kl, duration)
        else:
            d, text, fields = _defect(c, model, body, w, kl)
            defect_id += 1
            actions.append(Action(t, i, 'defect', text, defect=d, defect_id=defect_id,
                                  fields=fields))
            if 'duration_s' in body:
                end = t + c.number(body, 'duration_s', w, 0.0, duration, 's')
                ends.append((end, Action(end, i, 'defect_end', f'end of {text}',
                                         defect_id=defect_id)))
                ends.sort(key=lambda e: e[0])
    actions += [e[1] for e in ends if e[0] <= duration]
    actions.sort(key=lambda a: a.time)              # stable: file order at equal times
    actions.insert(0, start)                        # the state at 0 s, as ground truth
    return Scenario(name=name.strip(), description=str(desc or ''), path=path,
                    duration_s=duration, parameters=params, actions=tuple(actions),
                    n_steps=len(steps))


def _flatten(d, prefix=''):
    """{dotted name: (value, line)} of a (nested: vibrometer: {seed: 3}) parameter mapping."""
    out = {}
    for k, val in d.items():
        if isinstance(val, dict):
            out.update(_flatten(val, f'{prefix}{k}.'))
        else:
            out[f'{prefix}{k}'] = (val, d.lines.get(k, d.line))
    return out


def _checked(c: _Checker, v: dict, model, action: Action, body, where) -> Action:
    """The action's changes through the node's validator on the timeline so far (``v`` is
    updated)."""
    cand = dict(v, **action.changes)
    try:
        S.validate(cand, list(action.changes), model, speed_now_rpm=v['speed_rpm'])
    except ValueError as e:
        key = next((k for k in body if k in str(e) or _param_of(k) in str(e)), None)
        line = body.lines.get(key, body.line) if key else body.line
        c.fail(line, f'{where}.{key}' if key else where, str(e))
    v.update(action.changes)
    return action


def _param_of(key: str) -> str:
    return {'to_rpm': 'speed_rpm', 'rate_rpm_s': 'spindle_acceleration_rpm_s',
            'to_gmm': 'unbalance_gmm', 'add_gmm': 'unbalance_gmm'}.get(key, key)


def _drift(c: _Checker, v, model, t, i, body, w, kl, duration) -> list:
    if 'parameter' not in body or 'rate_per_h' not in body:
        c.fail(kl, w, 'parameter and rate_per_h are needed')
    name = body['parameter']
    if name not in DRIFTABLE:
        c.fail(body.lines['parameter'], f'{w}.parameter',
               f'{name!r}: allowed {", ".join(DRIFTABLE)}')
    rate = c.number(body, 'rate_per_h', w, -1e6, 1e6, f'{S.SPEC[name].unit}/h')
    if rate == 0.0:
        c.fail(body.lines['rate_per_h'], f'{w}.rate_per_h', 'must not be 0')
    start = v[name]
    if ('duration_s' in body) == ('to' in body):
        c.fail(kl, w, 'give one of duration_s, to')
    if 'to' in body:
        to = c.number(body, 'to', w)
        if (to - start) * rate <= 0:
            c.fail(body.lines['to'], f'{w}.to', f'{to:g} is not reached from {start:g} at '
                   f'{rate:g} {S.SPEC[name].unit}/h')
        span = (to - start) / rate * 3600.0
    else:
        span = c.number(body, 'duration_s', w, 1e-3, 3600.0, 's')
    span = min(span, duration - t)
    n = max(1, int(math.ceil(span / DRIFT_UPDATE_S - 1e-9)))
    unit = S.SPEC[name].unit
    out = []
    for k in range(1, n + 1):
        tk = t + min(k * DRIFT_UPDATE_S, span)
        val = start + rate * (tk - t) / 3600.0
        val = round(val, 9)
        text = (f'drift {name} {start:g} -> {val:.4g} {unit} ({rate:g} {unit}/h, '
                f'{"end" if k == n else f"{k}/{n}"})')
        out.append(_checked(c, v, model, Action(tk, i, 'drift', text, {name: val},
                                                fields=(('parameter', name),
                                                        ('rate_per_h', rate))), body, w))
    return out


def _defect(c: _Checker, model, body, w, kl):
    for k in ('bearing', 'location', 'depth_um'):
        if k not in body:
            c.fail(kl, w, f'{k} missing (bearing, location and depth_um are needed)')
    kw = {}
    for k in ('depth_um', 'width_mm', 'angle_deg', 'slip_percent', 'seed'):
        if k in body:
            kw[k] = c.number(body, k, w, *bf.DEFECT_RANGES[k])
    if 'seed' in kw:
        if int(kw['seed']) != kw['seed']:
            c.fail(body.lines['seed'], f'{w}.seed', 'a whole number')
        kw['seed'] = int(kw['seed'])
    if isinstance(body['bearing'], int) and not isinstance(body['bearing'], bool):
        body['bearing'] = str(body['bearing'])          # (a bearing number: 6205)
    for k in ('bearing', 'location'):
        if not isinstance(body[k], str):
            c.fail(body.lines[k], f'{w}.{k}', f'{body[k]!r} must be a name')
    try:
        d = bf.make_defect(model, body['bearing'], body['location'], **kw)
    except ValueError as e:
        key = next((k for k in body if str(e).startswith(k)), 'bearing')
        c.fail(body.lines.get(key, kl), f'{w}.{key}', str(e))
    b = model.bearing(d.side)
    text = (f'defect {d.location} {b.name} ({"front" if d.side == "left" else "rear"}) '
            f'{d.depth * 1e6:g} um x {d.width * 1e3:g} mm, slip {d.slip * 100:g} %')
    fields = (('bearing', b.name), ('location', d.location), ('depth_um', d.depth * 1e6),
              ('width_mm', d.width * 1e3), ('slip_percent', d.slip * 100))
    return d, text, fields


# --- playing ------------------------------------------------------------------------------------
class ScenarioPlayer:
    """The scenario's actions at their block boundaries of a run at ``fs`` in ``block``-sample
    blocks. Boundary ``b`` (a multiple of ``block``) is the time b / fs; an action at time t
    takes effect at the first boundary b >= t fs, i.e. from sample b + 1 on."""

    def __init__(self, scenario: Scenario, fs: float, block: int):
        self.scenario = scenario
        self.fs = fs
        self.block = int(block)
        self._due = [(self.boundary(a.time), a) for a in scenario.actions]
        self._next = 0
        self.current = None                 # the last action taken
        self.current_index = 0

    def boundary(self, t: float) -> int:
        return int(math.ceil(t * self.fs / self.block - 1e-9)) * self.block

    def take(self, next_index: int) -> list:
        """[(boundary, action)] due before sample ``next_index`` (not taken before)."""
        out = []
        while self._next < len(self._due) and self._due[self._next][0] < next_index:
            out.append(self._due[self._next])
            self._next += 1
        if out:
            self.current = out[-1][1]
        return out

    def samples_to_next(self, next_index: int) -> int | None:
        """Samples from ``next_index`` to the next action's boundary (None: no more)."""
        if self._next >= len(self._due):
            return None
        return max(1, self._due[self._next][0] + 1 - next_index)

    @property
    def done(self) -> bool:
        return self._next >= len(self._due)

    def status(self) -> list:
        """(key, value) pairs for /diagnostics: the scenario and its step."""
        sc = self.scenario
        a = self.current
        step = (f'{a.step + 1}/{sc.n_steps} {a.kind}: {a.text}' if a is not None
                else f'0/{sc.n_steps}: not started')
        if a is not None and a.kind == 'start':
            step = f'0/{sc.n_steps} {a.text}'
        return [('scenario', sc.name), ('scenario_step', step),
                ('scenario_done', self.done)]


def event_values(scenario: Scenario, action: Action, boundary: int, fs: float) -> list:
    """The ground truth of one action as (key, value) pairs."""
    vals = [('scenario', scenario.name), ('step', action.step + 1), ('kind', action.kind),
            ('time_s', boundary / fs), ('scheduled_s', action.time)]
    vals += list(action.changes.items()) + list(action.fields)
    if action.defect_id >= 0:
        vals.append(('defect_id', action.defect_id))
    return vals


__all__ = ['Scenario', 'ScenarioError', 'Action', 'ScenarioPlayer', 'load_scenario',
           'parse_scenario', 'event_values', 'KINDS', 'DRIFT_UPDATE_S']
