"""The node's ROS interface as data: topic names, types, QoS, units, rates and frame; no rclpy.

One table for everything that publishes, records, replays or checks these topics: the node
(:mod:`spindle_sim.ros.node` turns each entry into an rclpy publisher, with rclpy's QoS
overrides), the headless recorder (:mod:`spindle_sim.engine.sinks` writes the same offered QoS
into its MCAP files), replay, the docs' topic table and the tests. Names are relative to the
node's namespace unless they start with ``/``. A new topic is one more :class:`Topic` row.

QoS (REP 2003): every topic (but ``scenario/events``, transient local: a late subscriber
gets the scenario's steps so far) is *published* with the system default profile (reliable, keep
last, volatile), which serves reliable subscribers (rclpy's and ``ros2 topic echo``'s default)
and best-effort ones (``qos_profile_sensor_data``) alike. A user changes reliability, history
and depth per topic with rclpy's QoS overrides, e.g. in a params file::

    /**:
      ros__parameters:
        qos_overrides:
          /vibrometer/displacement:
            publisher: {reliability: best_effort, depth: 5}
"""

from __future__ import annotations

from dataclasses import dataclass

NODE_NAME = 'spindle_sim'
FRAME_ID = 'spindle_shaft_end'


@dataclass(frozen=True)
class Qos:
    """The offered QoS of a topic (history keep_last, liveliness automatic, no deadline)."""

    depth: int
    reliability: str = 'reliable'          # 'reliable' | 'best_effort'
    durability: str = 'volatile'           # 'volatile' | 'transient_local'


@dataclass(frozen=True)
class Topic:
    key: str             # short name used in code and in the record_topics parameter
    name: str            # ROS name (relative to the node's namespace unless absolute)
    type: str            # pkg/msg/Type
    qos: Qos
    rate: str            # what a subscriber gets, for README and tools
    units: str = ''      # what the fields hold, SI
    plots: str = ''      # what plots it without code

    @property
    def absolute(self) -> str:
        """The name in the root namespace (what recordings made by the headless path use)."""
        return self.name if self.name.startswith('/') else '/' + self.name


SYSTEM_DEFAULT_DEPTH = 10      # rmw's system default profile: reliable, keep last 10


def _spectrum(axis: str, plots: str) -> Topic:
    """vibrometer/spectrum/<axis>: the amplitude spectrum of one direction, SI."""
    return Topic(f'spectrum_{axis}', f'vibrometer/spectrum/{axis}',
                 'geometry_msgs/msg/PolygonStamped', Qos(SYSTEM_DEFAULT_DEPTH), 'spectrum_rate_hz',
                 f'polygon.points[k]: x = frequency in Hz, y = amplitude in m ({axis} direction), '
                 'z = 0', plots)


def _harmonic(key: str, units: str, plots: str) -> Topic:
    """vibrometer/harmonics/<key>: one fit of a harmonic (1X, 2X) of the measured x, y."""
    return Topic(key, f'vibrometer/harmonics/{key}', 'geometry_msgs/msg/Vector3Stamped',
                 Qos(SYSTEM_DEFAULT_DEPTH), 'spectrum_rate_hz (while not ramping)', units, plots)


TOPICS = (
    Topic('displacement', 'vibrometer/displacement', 'sensor_msgs/msg/PointCloud2',
          Qos(SYSTEM_DEFAULT_DEPTH), 'publish_rate_hz blocks of sample_rate_hz / publish_rate_hz '
          'samples', 'x, y in m, t in s since header.stamp (FLOAT64 fields)',
          'code (spindle_sim.ros.messages.cloud_to_arrays), recordings, analyze'),
    Topic('decimated', 'vibrometer/displacement_decimated', 'geometry_msgs/msg/Vector3Stamped',
          Qos(100), 'decimated_rate_hz, one sample per message, evenly paced',
          'vector.x, vector.y in m, z = 0', 'Foxglove / PlotJuggler / rqt_plot: .vector.x, .y'),
    Topic('wideband', 'vibrometer/displacement_wideband', 'geometry_msgs/msg/Vector3Stamped',
          Qos(100), 'wideband_rate_hz (4 kHz), one sample per message, evenly paced',
          'vector.x, vector.y in m, z = 0; flat to 0.4 x wideband_rate_hz (1.6 kHz: 4X at '
          '24000 rpm)', 'Foxglove / PlotJuggler: .vector.x, .vector.y against header.stamp'),
    _spectrum('x', 'Foxglove Plot, x axis "path (current)": .polygon.points[:].x against [:].y'),
    _spectrum('y', 'as vibrometer/spectrum/x'),
    _harmonic('amplitude_1x',
              '1X amplitude of the measured x, y in m (fit over the last second), z = 0',
              'Foxglove / PlotJuggler: .vector.x, .vector.y'),
    _harmonic('phase_1x',
              '1X phase of x, y in rad: x = a + A cos(theta - phase), theta the shaft angle',
              'Foxglove / PlotJuggler: .vector.x, .vector.y'),
    _harmonic('amplitude_2x', '2X amplitude of the measured x, y in m, z = 0', 'as amplitude_1x'),
    _harmonic('phase_2x', '2X phase of x, y in rad (A cos(2 theta - phase))', 'as phase_1x'),
    Topic('state', 'spindle/state', 'sensor_msgs/msg/JointState', Qos(SYSTEM_DEFAULT_DEPTH),
          'once per block (publish_rate_hz)',
          'joints spindle (position: shaft angle in rad, wrapped to [0, 2 pi); velocity: speed '
          'in rad/s), target_speed (velocity, rad/s), clearance and interference (position, m, '
          'as simulated: ramped), unbalance (position, kg m)',
          'Foxglove / PlotJuggler: .velocity[0], .position[2] ...'),
    Topic('spectrum', 'vibrometer/spectrum', 'std_msgs/msg/Float64MultiArray',
          Qos(SYSTEM_DEFAULT_DEPTH), 'spectrum_rate_hz',
          'amplitudes in um, x row then y row; bin_hz=<df> in layout.dim[1].label (kept for '
          'code and old recordings; vibrometer/spectrum/x, /y are the SI ones)', 'code'),
    Topic('diagnostics', '/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray',
          Qos(SYSTEM_DEFAULT_DEPTH), '1 Hz (wall clock; once per simulated second when headless)',
          'strings, units in the keys', 'rqt_runtime_monitor, Foxglove Diagnostics panel'),
    Topic('clock', '/clock', 'rosgraph_msgs/msg/Clock', Qos(1), 'once per block',
          'simulated time of the last published sample', 'use_sim_time subscribers'),
    # ground truth of a scenario (scenario_file): one message per step when it takes effect;
    # transient local so that a late subscriber still gets the steps so far
    Topic('events', 'scenario/events', 'diagnostic_msgs/msg/DiagnosticArray',
          Qos(100, 'reliable', 'transient_local'), 'when a scenario step takes effect',
          'ground truth of a scenario (scenario_file): step, time, values (docs/scenarios.md)',
          'ros2 topic echo, recordings'),
)
# topics only a scenario publishes (recordings without one leave them out)
SCENARIO_KEYS = ('events',)
TOPIC = {t.key: t for t in TOPICS}
STATE_JOINTS = ('spindle', 'target_speed', 'clearance', 'interference', 'unbalance')
HARMONIC_KEYS = ('amplitude_1x', 'phase_1x', 'amplitude_2x', 'phase_2x')

# record_topics names (relative, as before): the topic names without a leading '/'
RECORDABLE = tuple(t.name.lstrip('/') for t in TOPICS)


def topic_by_name(name: str) -> Topic:
    """The table entry of a relative or absolute topic name."""
    n = name.lstrip('/')
    for t in TOPICS:
        if t.name.lstrip('/') == n:
            return t
    raise KeyError(name)


def recorded_keys(keys, scenario: bool) -> tuple:
    """``keys`` without the scenario's topics when no scenario plays."""
    return tuple(k for k in keys if scenario or k not in SCENARIO_KEYS)


__all__ = ['NODE_NAME', 'FRAME_ID', 'Qos', 'Topic', 'TOPICS', 'TOPIC', 'RECORDABLE',
           'SYSTEM_DEFAULT_DEPTH', 'STATE_JOINTS', 'HARMONIC_KEYS', 'topic_by_name',
           'SCENARIO_KEYS', 'recorded_keys']
