"""Real-time factor while the clearance ramps: the node at 20000 rpm, clearance_um set from 4 to
30 (a ramp of 52 rebuilds, one per block), each /diagnostics interval's real-time factor for the
seconds after. Target: every interval >= 0.9 (was 0.16-0.20 for ~12 s: every ramp rebuild
recomputed the shaft's modes, and a free ring's zero eigenvalue asked for 16 RK4 substeps).

Also prints the in-process figures of the same ramp as fast as possible (wall time of the
rebuilds, substeps), which do not depend on DDS.

    .venv/bin/python bench/bench_clearance_ramp.py [--seconds 15] [--rpm 20000]
"""

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', str(os.getpid() % 100 + 1))

import rclpy  # noqa: E402
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_node import started_node  # noqa: E402


def in_process(rpm: float, target: float) -> str:
    from spindle_sim.core.params import load_model
    from spindle_sim.engine import headless as H
    from spindle_sim.engine.pipeline import Simulation

    class Sink:
        def write(self, *a):
            pass

        def ok(self):
            return True

    class Log:
        def info(self, text):
            pass
        warning = error = info

    m = load_model()
    H.values_for(m, speed_rpm=rpm, clearance_um=target)       # accepted, or say why not
    sim = Simulation(H.values_for(m, speed_rpm=rpm, clearance_um=4.0), m, Sink(), Log())
    integ = sim.integ
    builds = []
    build = integ.worker.build

    def timed(req):
        t = time.perf_counter()
        r = build(req)
        builds.append((time.perf_counter() - t, r.substeps))
        return r
    integ.worker.build = timed
    for _ in range(10):
        integ.chunk(1, sync=True)
    t0, n0 = time.perf_counter(), integ.next_index
    sim.apply({'clearance_um': target})
    while True:
        integ.chunk(1, sync=True)
        if not integ.ramping and integ.worker.idle:
            break
    wall = time.perf_counter() - t0
    sim_s = (integ.next_index - n0) / sim.fs
    return (f'in process: ramp 4 -> {target:g} um at {rpm:g} rpm: {sim_s:.2f} s simulated in '
            f'{wall:.2f} s wall ({sim_s / wall:.2f}x real time), {len(builds)} rebuilds, '
            f'{sum(b[0] for b in builds):.2f} s in them, substeps max '
            f'{max(b[1] for b in builds)}')


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--seconds', type=float, default=15.0, help='measured after the change')
    p.add_argument('--rpm', type=float, default=20000.0, help='speed (20000)')
    p.add_argument('--clearance-um', type=float, default=20.0,
                   help='clearance ramped to from 4 um (20: at 20000 rpm the validator refuses '
                        '30 um with the default 20 g mm, its trial run diverges)')
    args = p.parse_args(argv)
    print(in_process(args.rpm, args.clearance_um), flush=True)
    rclpy.init()
    try:
        with started_node('clearance_ramp_probe', ('-p', f'speed_rpm:={args.rpm!r}',
                                                   '-p', "record_path:=''")) as (
                _, ex, probe, env):
            end = time.monotonic() + 20.0                  # the speed reached, settled
            while time.monotonic() < end and not any(
                    float(d.get('speed_rpm', 0)) == args.rpm for _, d in probe.diags[-1:]):
                ex.spin_once(timeout_sec=0.05)
            node = rclpy.create_node('clearance_ramp_client')
            ex.add_node(node)
            cli = node.create_client(SetParameters, '/spindle_sim/set_parameters')
            cli.wait_for_service(timeout_sec=10.0)
            fut = cli.call_async(SetParameters.Request(parameters=[Parameter(
                name='clearance_um', value=ParameterValue(
                    type=ParameterType.PARAMETER_DOUBLE, double_value=args.clearance_um))]))
            while not fut.done():
                ex.spin_once(timeout_sec=0.05)
            assert fut.result().results[0].successful, fut.result().results[0].reason
            t_set = time.monotonic()
            n_before = len(probe.diags)
            end = t_set + args.seconds
            while time.monotonic() < end:
                ex.spin_once(timeout_sec=0.05)
            after = probe.diags[n_before + 1:]
    finally:
        rclpy.try_shutdown()
    rtf = [float(d['real_time_factor']) for _, d in after if d['real_time_factor'] != 'n/a']
    ok = rtf and min(rtf) >= 0.9
    print(f'node: {len(rtf)} /diagnostics intervals after clearance_um 4 -> '
          f'{args.clearance_um:g} at {args.rpm:g} '
          f'rpm: real-time factor min {min(rtf):.3f}, mean {sum(rtf) / len(rtf):.3f} '
          f'(target every interval >= 0.9: {"ok" if ok else "MISSED"}); load '
          f'{os.getloadavg()[0]:.1f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
