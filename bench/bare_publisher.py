"""The ROS floor of the node's CPU: a bare rclpy publisher of the node's messages at their rates.

The engine runs headless first (``--sim-seconds`` of the default settings, as fast as possible),
its messages kept as the exact CDR bytes the node publishes; then this process creates the same
publishers (same topics, types and QoS as the node) and publishes those bytes again, in a loop,
each at its simulated time paced by the wall clock, until SIGINT: every message due is sent,
then the loop sleeps ``DEC_PAUSE_S`` (1 ms), as the node's decimated thread sends its
streams. No simulation runs meanwhile: its CPU is what ROS itself costs for the node's traffic.
``bench_node.py --bare`` measures it next to the node. Prints ``ready`` once publishing.
"""

import argparse
import os
import signal
import sys
import time
from pathlib import Path

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


class ListSink:
    def __init__(self):
        self.messages = []

    def write(self, key, data, ns):
        self.messages.append((ns, key, bytes(data)))

    def ok(self):
        return True


def node_messages(seconds: float, rotor: str | None) -> list:
    """(simulated ns, topic key, CDR bytes) of ``seconds`` of the node's default run."""
    from spindle_sim.core.params import load_model
    from spindle_sim.engine import settings as S
    from spindle_sim.engine.pipeline import Simulation

    class Log:
        def __getattr__(self, name):
            return lambda *a, **k: None

    model = load_model()
    values = dict(S.defaults(), **S.model_defaults(model), real_time_factor=0.0)
    if rotor:
        values['rotor_model'] = rotor
    sink = ListSink()
    sim = Simulation(values, model, sink, Log())
    fs = values['sample_rate_hz']
    sim.run(int(round(seconds * fs)), diagnostics_every=int(round(fs)))
    return sorted(sink.messages, key=lambda m: m[0])


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--sim-seconds', type=float, default=2.0)
    p.add_argument('--rotor', default=None)
    a = p.parse_args(argv)
    msgs = node_messages(a.sim_seconds, a.rotor)
    import rclpy

    from spindle_sim.engine.pipeline import DEC_PAUSE_S as TICK_S
    from spindle_sim.interface import TOPICS
    from spindle_sim.ros.node import qos
    from spindle_sim.ros.types import message_class
    rclpy.init()
    node = rclpy.create_node('bare_publisher')
    pubs = {t.key: node.create_publisher(message_class(t.type), t.name, qos(t)) for t in TOPICS}
    stop = []
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    t0_ns = msgs[0][0]
    period = (msgs[-1][0] - t0_ns) * 1e-9 + 0.01
    print('ready', len(msgs), flush=True)
    # the node's schedule: its decimated thread sends what is due, then sleeps DEC_PAUSE_S; here
    # the blocks go out on the same passes (the node's publish thread wakes for them on its own:
    # ~100 more wake-ups a second there, not here)
    start = time.monotonic()
    cycle = 0
    i = 0
    while not stop:
        now = time.monotonic()
        while True:                           # every message due by now
            ns, key, data = msgs[i]
            if start + cycle * period + (ns - t0_ns) * 1e-9 > now:
                break
            pubs[key].publish(data)
            i += 1
            if i == len(msgs):
                i = 0
                cycle += 1
        time.sleep(TICK_S)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
