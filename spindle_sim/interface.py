"""The node's ROS interface as data: topic names, types, QoS and frame, with no rclpy in it.

One table for everything that publishes, records, replays or checks these topics: the node
(:mod:`spindle_sim.ros.node` turns each entry into an rclpy publisher), the headless recorder
(:mod:`spindle_sim.engine.sinks` writes the same offered QoS into its MCAP files), replay and
the tests. Names are relative to the node's namespace unless they start with ``/``.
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

    @property
    def absolute(self) -> str:
        """The name in the root namespace (what recordings made by the headless path use)."""
        return self.name if self.name.startswith('/') else '/' + self.name


# qos_profile_sensor_data (best effort, depth 5) for the 100 kHz stream: a late block is
# worthless; reliable for the 1 kHz stream so that a default-QoS subscriber gets every sample.
TOPICS = (
    Topic('displacement', 'vibrometer/displacement', 'sensor_msgs/msg/PointCloud2',
          Qos(5, 'best_effort'), 'publish_rate_hz blocks of sample_rate_hz / publish_rate_hz '
          'samples'),
    Topic('decimated', 'vibrometer/displacement_decimated', 'geometry_msgs/msg/Vector3Stamped',
          Qos(100), 'decimated_rate_hz, one sample per message, evenly paced'),
    Topic('spectrum', 'vibrometer/spectrum', 'std_msgs/msg/Float64MultiArray', Qos(5),
          'spectrum_rate_hz'),
    Topic('diagnostics', '/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', Qos(10),
          '1 Hz (wall clock; once per simulated second when headless)'),
    Topic('clock', '/clock', 'rosgraph_msgs/msg/Clock', Qos(1), 'once per block'),
    # ground truth of a scenario (scenario_file): one message per step when it takes effect
    Topic('events', 'scenario/events', 'diagnostic_msgs/msg/DiagnosticArray',
          Qos(100, 'reliable', 'transient_local'), 'when a scenario step takes effect'),
)
# topics only a scenario publishes (recordings without one leave them out)
SCENARIO_KEYS = ('events',)
TOPIC = {t.key: t for t in TOPICS}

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
           'topic_by_name', 'SCENARIO_KEYS', 'recorded_keys']
