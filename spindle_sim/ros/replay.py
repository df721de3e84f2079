"""``spindle_replay``: republish a recording (MCAP) or a measured record (CSV) on the live
node's topics, with the original timing, a rate factor and looping, publishing ``/clock``.

A recording's messages go out byte for byte (its CDR is what rclpy would send), on publishers
with each channel's recorded QoS; a measured record becomes ``/vibrometer/displacement`` blocks
and ``/clock``, as :mod:`spindle_sim.io.playback` describes. Message i is published at
wall time start + (t_i - t_0) / rate; with ``--loop`` the file starts again after its end (the
recorded clock then jumps back, as ``ros2 bag play --loop`` does).
"""

from __future__ import annotations

import argparse
import sys
import threading
import time

import rclpy
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile

from ..interface import topic_by_name
from ..io.playback import open_source
from .types import message_class, qos_profile


def qos_of(info) -> QoSProfile:
    """The QoS to replay a channel with: the node's own for its topics (reliable, REP 2003,
    also for recordings made when the displacement was best effort), else the recorded one."""
    try:
        q = topic_by_name(info.topic).qos
        return qos_profile(q.depth, q.reliability, q.durability)
    except KeyError:
        return qos_profile(info.depth, info.reliability, info.durability)


class ReplayNode(Node):
    """Publishes ``source`` in a background thread; ``done`` is set at the end (no loop)."""

    def __init__(self, source, rate: float = 1.0, loop: bool = False, *, context=None,
                 node_name: str = 'spindle_replay'):
        super().__init__(node_name, context=context)
        if not 0 < rate < float('inf'):
            raise ValueError(f'rate={rate:g} must be a finite number > 0')
        self.source, self.rate, self.loop = source, float(rate), loop
        self.pubs = {t: self.create_publisher(message_class(i.type), t, qos_of(i))
                     for t, i in source.topics.items()}
        self.published = 0
        self.loops = 0
        self.done = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name='spindle_replay', daemon=True)

    def start(self) -> None:
        self._thread.start()

    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                t0 = start = None
                for item in self.source.items():
                    if self._stop.is_set():
                        return
                    if t0 is None:
                        t0, start = item.time_ns, time.monotonic()
                    due = start + (item.time_ns - t0) * 1e-9 / self.rate
                    wait = due - time.monotonic()
                    if wait > 0 and self._stop.wait(wait):
                        return
                    self.pubs[item.topic].publish(item.data)
                    self.published += 1
                self.loops += 1
                if not self.loop or t0 is None:
                    return
        except Exception as exc:                       # noqa: BLE001 - report, do not hang
            self.get_logger().error(f'replay stopped: {exc}')
        finally:
            self.done.set()

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)


DESCRIPTION = """\
Republish a recording (MCAP) or a measured record (CSV) on the live node's topics, with the
original timing, a rate factor and looping, publishing /clock. A recording's messages go out
byte for byte on publishers with each channel's recorded QoS; a measured record becomes
/vibrometer/displacement blocks and /clock. ROS arguments go after --ros-args."""

MEASURED_ONLY = 'applies only to measured records (a .csv, or an .mcap with --measured)'


def _parser():
    from ..cli.output import version_text
    p = argparse.ArgumentParser(prog='spindle_replay', description=DESCRIPTION)
    p.add_argument('file', help='a recording (.mcap) or a measured record (.csv)')
    p.add_argument('--rate', type=float, default=1.0,
                   help='playback rate factor, 0.001 to 1000 (default 1: recorded timing)')
    p.add_argument('--loop', action='store_true', help='start again at the end')
    p.add_argument('--topics', nargs='+', default=None, metavar='TOPIC',
                   help='replay only these topics of a recording (default: all)')
    p.add_argument('--measured', action='store_true',
                   help='treat an .mcap as a measured record (float array / stamped vector)')
    p.add_argument('--block-samples', type=int, default=None, metavar='N',
                   help='samples per displacement block for measured records (default 1000)')
    p.add_argument('--unit', default=None,
                   help='displacement unit of a measured record if the file does not say '
                        '(m, mm, um, nm, V or mV with --scale-um-per-v)')
    p.add_argument('--scale-um-per-v', type=float, default=None, metavar='UM_PER_V',
                   help='vibrometer scale of a measured record in volts')
    p.add_argument('--topic', default=None,
                   help='measured topic in an .mcap given with --measured (default: found)')
    p.add_argument('--version', action='version', version=version_text('spindle_replay'),
                   help='print the version and exit')
    return p


def _check(args) -> None:
    """ValueError for a bad rate or a measured-record flag given for a recording."""
    from ..core.params import check_range
    check_range('rate', args.rate, 1e-3, 1e3, 'x')
    if str(args.file).endswith('.mcap') and not args.measured:
        for attr, flag in (('block_samples', '--block-samples'), ('unit', '--unit'),
                           ('scale_um_per_v', '--scale-um-per-v'), ('topic', '--topic')):
            if getattr(args, attr) is not None:
                raise ValueError(f'{flag} {MEASURED_ONLY}')


def describe(path, source, rate: float, loop: bool) -> str:
    """The start-up line: what is replayed, how many messages, at what rate."""
    n, span = source.extent()
    count = 'messages' if n is None else f'{n} messages'
    over = '' if span is None else f' over {span:.3f} s'
    return (f'replaying {path}: {count} on {len(source.topics)} topics '
            f'({", ".join(sorted(source.topics))}){over} at rate {rate:g}x'
            + (', looping' if loop else ''))


def main(argv=None) -> int:
    from ..cli.output import error_text
    argv = sys.argv if argv is None else argv
    args = _parser().parse_args(rclpy.utilities.remove_ros_args(argv)[1:])
    opts = {k: getattr(args, k) for k in ('unit', 'scale_um_per_v', 'topic')
            if getattr(args, k) is not None}
    try:
        _check(args)
        source = open_source(args.file, args.topics, args.block_samples or 1000, args.measured,
                             **opts)
    except ValueError as exc:
        print(f'spindle_replay: error: {error_text(exc)}', file=sys.stderr)
        return 2
    except OSError as exc:                      # missing or unreadable file
        print(f'spindle_replay: error: {error_text(exc)}', file=sys.stderr)
        return 1
    rclpy.init(args=argv)
    node = None
    try:
        node = ReplayNode(source, args.rate, args.loop)
        node.get_logger().info(describe(args.file, source, args.rate, args.loop))
        node.start()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while rclpy.ok() and not node.done.is_set():
            executor.spin_once(timeout_sec=0.1)
        return 0
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    except ValueError as exc:
        print(f'spindle_replay: error: {error_text(exc)}', file=sys.stderr)
        return 2
    finally:
        if node is not None:
            node.stop()
            for pub in node.pubs.values():   # let reliable subscribers get the last messages
                try:
                    pub.wait_for_all_acked(Duration(seconds=1.0))
                except Exception:            # noqa: BLE001 - best effort at shutdown
                    pass
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    raise SystemExit(main())
