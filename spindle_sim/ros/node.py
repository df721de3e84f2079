"""ROS 2 node ``spindle_sim``: the engine's messages published, its parameters as ROS parameters.

The simulation itself (threads, pacing, vibrometer, retunes) is the rclpy-free
:class:`spindle_sim.engine.pipeline.Simulation`; this node declares the parameters of
:mod:`spindle_sim.engine.settings` with descriptors, validates changes in the on-set callback,
applies them in the post-set callback, creates the publishers of :data:`spindle_sim.interface
.TOPICS` and is the engine's sink: every message arrives as exact CDR and is published as such
(and recorded, when ``record_path`` is set, by a background MCAP sink). ``/diagnostics`` comes
from a 1 Hz timer.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
import time

import rclpy
from rcl_interfaces.msg import SetParametersResult
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.qos_overriding_options import QoSOverridingOptions
from rclpy.signals import SignalHandlerOptions

from .. import __version__
from ..core.params import load_model
from ..engine import settings as S
from ..engine.messages import ERROR
from ..engine.pipeline import Simulation
from ..engine.sinks import BackgroundSink, McapSink, resolve_path
from ..interface import NODE_NAME, TOPICS, Qos, recorded_keys
from .params import descriptor
from .types import message_class, qos_profile

REASON_MAX = 300               # characters of a rejected value echoed in the reason
USE_SIM_TIME_REFUSED = ('use_sim_time=true: spindle_sim publishes /clock itself and keeps wall '
                        'time; subscribers that want simulated time set use_sim_time')


def qos(topic) -> QoSProfile:
    """The rclpy QoSProfile of a topic of the interface table (before QoS overrides)."""
    return qos_profile(topic.qos.depth, topic.qos.reliability, topic.qos.durability)


def offered(profile: QoSProfile) -> Qos:
    """The interface table's words for what a publisher offers (for recordings)."""
    return Qos(int(profile.depth) or 1,
               'best_effort' if profile.reliability == ReliabilityPolicy.BEST_EFFORT
               else 'reliable',
               'transient_local' if profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
               else 'volatile')


class SpindleSimNode(Node):
    """The ``spindle_sim`` node: parameters, publishers, diagnostics around the engine."""

    def __init__(self, *, context=None, parameter_overrides=None, start: bool = True,
                 status_line: bool = False, model=None):
        super().__init__(NODE_NAME, context=context, parameter_overrides=parameter_overrides)
        if self.get_parameter('use_sim_time').value:     # as param set refuses it later
            raise ValueError(USE_SIM_TIME_REFUSED)
        # the model first (OSError / ValueError naming the file: no start on a bad model file):
        # its unbalance and preload are the defaults of unbalance_gmm and preload_n
        spec = S.SPEC['model_config']
        path = self.declare_parameter(spec.name, spec.default, descriptor(spec)).value
        self._model = model or load_model(path or None)
        own = S.model_defaults(self._model)
        declared = {}
        for spec in S.SPECS:
            if spec.name != 'model_config':
                # ranges that the read-only values declared before make exact (bandwidth)
                spec = S.spec_for(spec.name, declared)
                declared[spec.name] = self.declare_parameter(
                    spec.name, own.get(spec.name, spec.default), descriptor(spec)).value
        self._values = {s.name: self.get_parameter(s.name).value for s in S.SPECS}
        S.validate(self._values, list(self._values), self._model)   # ValueError: bad start
        # a scenario (read-only scenario_file): refused before the start with its line and
        # field (ScenarioError is a ValueError); its parameters become the node's
        self.scenario = None
        if self._values['scenario_file']:
            from ..engine.scenario import load_scenario
            self.scenario = load_scenario(self._values['scenario_file'], self._model,
                                          self._values)
            if self.scenario.parameters:
                self.set_parameters([Parameter(k, value=v)
                                     for k, v in self.scenario.parameters.items()])
                self._values.update(self.scenario.parameters)
        # rclpy's QoS overrides: qos_overrides.<topic>.publisher.{history,depth,reliability}
        # (read-only parameters, from a params file or -p at start-up)
        self.pubs = {t.key: self.create_publisher(
            message_class(t.type), t.name, qos(t),
            qos_overriding_options=QoSOverridingOptions.with_default_policies())
            for t in TOPICS}
        self.recorder = None
        self.record_error = ''
        # the validated parameters as a frozen SI configuration (engine.settings.Config): the
        # one conversion of um, rpm and g mm; a change goes to the engine as its names and
        # values, validated by the on-set callback, and becomes a new Config there
        self.engine = Simulation(S.configure(self._values, self._model), self._model, self,
                                 self.get_logger(), scenario=self.scenario)
        self._start_recording()
        self._guard_parameter_types()
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._on_parameters_set)
        self.status_line = status_line
        self.last_status = None
        self.diag_timer = self.create_timer(1.0, self._on_diagnostics)
        if start:
            self.start()

    def start(self) -> None:
        """Start the engine's threads."""
        self.engine.start()
        v = self._values
        self.get_logger().info(
            f'spindle_sim running: {v["speed_rpm"]:g} rpm, clearance {v["clearance_um"]:g} um, '
            f'interference {v["interference_um"]:g} um, {v["sample_rate_hz"]:g} Hz samples in '
            f'blocks of {self.engine.integ.block}, real_time_factor {v["real_time_factor"]:g}')

    # -- parameters ------------------------------------------------------------------------
    def _on_set_parameters(self, parameters) -> SetParametersResult:
        candidate = dict(self._values)
        names = []
        for p in parameters:
            if p.name == 'use_sim_time':
                if p.value:
                    return SetParametersResult(successful=False, reason=USE_SIM_TIME_REFUSED)
                continue
            if p.name not in S.SPEC:
                continue                # rclpy's own parameters: rclpy decides
            candidate[p.name] = p.value
            names.append(p.name)
        try:
            S.validate(candidate, names, self._model, speed_now_rpm=self.engine.speed_rpm)
        except ValueError as e:
            text = str(e)
            if len(text) > REASON_MAX:
                text = text[:REASON_MAX] + '...'
            return SetParametersResult(successful=False, reason=text)
        return SetParametersResult(successful=True)

    def _guard_parameter_types(self) -> None:
        """A request with a ParameterValue type rclpy does not know (10, 99, 255) makes its
        service callback raise, which ends the executor: answer it with a rejection instead."""
        known = {t.value for t in Parameter.Type}
        for srv in self.services:
            atomic = srv.srv_name.endswith('/set_parameters_atomically')
            if not (atomic or srv.srv_name.endswith('/set_parameters')):
                continue

            def guarded(request, response, inner=srv.callback, atomic=atomic):
                bad = [p for p in request.parameters if p.value.type not in known]
                if not bad:
                    return inner(request, response)
                why = '; '.join(f'{p.name}: parameter type {p.value.type} is not a ROS '
                                'parameter type (0-9)' for p in bad)[:REASON_MAX]
                if atomic:
                    response.result = SetParametersResult(successful=False, reason=why)
                else:
                    response.results = [SetParametersResult(
                        successful=False, reason=why if p.value.type not in known else
                        'not set: another parameter of the request has an unknown type')
                        for p in request.parameters]
                return response
            srv.callback = guarded

    def _on_parameters_set(self, parameters) -> None:
        changes = {p.name: p.value for p in parameters if p.name in S.SPEC}
        self._values.update(changes)
        if any(S.SPEC[k].group == 'recording' for k in changes):
            self._start_recording()
        engine = {k: v for k, v in changes.items() if S.SPEC[k].group != 'recording'}
        if engine:
            self.engine.apply(engine)

    # -- the engine's sink ----------------------------------------------------------------
    def write(self, key: str, data: bytes, log_ns: int) -> None:
        self.pubs[key].publish(data)
        rec = self.recorder
        if rec is not None:
            rec.write(key, data, log_ns, wait=self.engine.as_fast_as_possible)

    def ok(self) -> bool:
        return self.context.ok()

    # -- recording ---------------------------------------------------------------------------
    def _start_recording(self) -> None:
        """(Re)open the recording the record_* parameters describe; finalize the old one."""
        self._stop_recording()
        self.record_error = ''
        path = self._values['record_path']
        if not path:
            return
        keys = recorded_keys([t.key for t in TOPICS if t.name.lstrip('/') in
                              S.record_topics(self._values['record_topics'])],
                             self.scenario is not None)
        names = {t.key: self.pubs[t.key].topic_name for t in TOPICS}
        try:
            sink = McapSink(resolve_path(path), keys, self._values['record_compression'], names,
                            overwrite=False, qos={k: offered(p.qos_profile)
                                                  for k, p in self.pubs.items()})
        except (OSError, ValueError) as e:
            self.record_error = f'cannot record to {path}: {e}'
            self.get_logger().error(self.record_error)
            return
        self.recorder = BackgroundSink(sink, log=self.get_logger())
        self.get_logger().info(f'recording {", ".join(sink.names.values())} to {sink.path}')

    def _stop_recording(self) -> None:
        rec, self.recorder = self.recorder, None
        if rec is not None:
            rec.close()
            if rec.error:
                self.record_error = rec.error
            text = (f'recording finalized: {rec.path} ({rec.written} messages'
                    + (f', {rec.dropped} dropped' if rec.dropped else '') + ')')
            if self.context.ok():
                self.get_logger().info(text)
            else:                                   # shutting down: /rosout is gone
                print(f'[spindle_sim] {text}', file=sys.stderr)

    # -- diagnostics ---------------------------------------------------------------------------
    def _on_diagnostics(self) -> None:
        rec = self.recorder
        if rec is not None and rec.error:
            self._stop_recording()
            rec = None
        problems = [(ERROR, self.record_error)] if self.record_error else []
        extra = [('recording', rec.path if rec is not None else ''),
                 ('recorded_messages', rec.written if rec is not None else 0),
                 ('recording_dropped', rec.dropped if rec is not None else 0),
                 ('recording_error', self.record_error)]
        level, message, values = self.engine.report(time.monotonic(), problems, extra)
        stamp, data = self.engine.diagnostics_message(level, message, values)
        self.write('diagnostics', data, stamp)
        self.last_status = dict(values, level=level, message=message)
        if self.status_line:
            self._print_status(self.last_status)

    def _print_status(self, d) -> None:
        def um(v):
            return f'{v:6.3f}' if v == v else '   n/a'
        h1 = max(d['amplitude_1x_x_um'], d['amplitude_1x_y_um'])
        rtf = d['real_time_factor']
        line = (f'{d["speed_rpm"]:7.0f} rpm  1X {um(h1)} um  p-p {um(d["peak_to_peak_x_um"])} '
                f'/ {um(d["peak_to_peak_y_um"])} um (x/y)  RTF '
                f'{"  n/a" if rtf != rtf else f"{rtf:5.2f}"}  overruns {d["overruns"]}  '
                f'{d["motion"]}  [{("OK", "WARN", "ERROR", "STALE")[d["level"]]}]')
        if d['level']:
            line += f' {d["message"][:60]}'
        sys.stdout.write(('\r\x1b[2K' if sys.stdout.isatty() else '') + line +
                         ('' if sys.stdout.isatty() else '\n'))
        sys.stdout.flush()

    def shutdown(self) -> None:
        self.engine.stop()
        self._stop_recording()                 # finalize the file: summary and indexes
        if self.status_line and sys.stdout.isatty():
            sys.stdout.write('\n')


def middleware_defaults(environ=os.environ) -> dict:
    """What the node asks of the middleware unless the environment already says (before
    ``rclpy.init``): Fast DDS's UDP transport only, not its shared memory. Through shared
    memory, a subscriber killed without leaving makes every publish wait on its full port
    until its lease expires (5 killed: real-time factor 0.94, ~1400 overruns in the next 20 s);
    over UDP the sends do not wait on it (0.98, ~950 overruns) at the same CPU
    (``bench/bench_killed_subscribers.py``, ``bench/bench_node.py``). Returns what it set."""
    done = {}
    if 'FASTDDS_BUILTIN_TRANSPORTS' not in environ:
        environ['FASTDDS_BUILTIN_TRANSPORTS'] = done['FASTDDS_BUILTIN_TRANSPORTS'] = 'UDPv4'
    return done


def main(argv=None) -> int:
    """``spindle_node [--status] [--ros-args ...]``: run until SIGINT / SIGTERM, exit 0."""
    argv = list(sys.argv if argv is None else argv)
    from rclpy.utilities import remove_ros_args
    parser = argparse.ArgumentParser(prog='spindle_node', description=(
        'Real-time spindle simulator publishing laser-vibrometer displacement; ROS parameters '
        'via --ros-args -p name:=value or --params-file config/spindle_sim.yaml.'))
    parser.add_argument('--status', action='store_true',
                        help='print a live one-line status (speed, 1X, peak-to-peak, RTF)')
    parser.add_argument('--version', action='version', version=f'spindle_node {__version__}')
    args = parser.parse_args(remove_ros_args(argv)[1:])
    # Our own signal handling: a signal only asks the spin loop to end, so shutdown never
    # races the executor (rclpy's handler can invalidate the context inside spin()).
    stop = threading.Event()

    def on_signal(signum, frame):
        stop.set()
    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    middleware_defaults()
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    rc = 0
    try:
        if not stop.is_set():
            node = SpindleSimNode(status_line=args.status, start=False)
        if not stop.is_set():                  # (a first start compiles: signals wait)
            node.start()
            executor = SingleThreadedExecutor()
            executor.add_node(node)
            while not stop.is_set() and rclpy.ok():
                executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, ParameterException) as e:
        print(f'spindle_node: error: {e}', file=sys.stderr)
        rc = 2
    except Exception as e:                     # noqa: BLE001 - one line, then a clean stop
        print(f'spindle_node: error: {type(e).__name__}: {e}', file=sys.stderr)
        rc = 1
    finally:
        try:
            if node is not None:
                node.shutdown()
                node.destroy_node()
        finally:
            rclpy.try_shutdown()
            for s, h in old.items():
                signal.signal(s, h)
    return rc


if __name__ == '__main__':
    sys.exit(main())
