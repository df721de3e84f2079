"""Evaluate the fit-design grid in batches, on the local cores or on a Dask cluster.

One code path: the grid's pending points are cut into batches (:func:`make_batches`) and each
batch goes through :func:`evaluate_batch`, either in this process one after the other (each batch
uses every core through ``analysis.sweep``'s numba threads) or submitted to a
``dask.distributed.Client`` (``scheduler='tcp://host:port'``), one task per batch. Finished
batches are written to the :class:`~.store.ResultStore` as they come back, so an interrupted run
picks up where it stopped.

**Every point is computed independently of its batch.** ``evaluate_batch`` runs one
``analysis.sweep`` per (speed, interference) cell: ``systems_for`` then solves the inner-ring
(Jones) stiffness of that single speed and interference, which is what ``spindle-sim poincare``
computes for the point alone; the outer-ring state, the static equilibrium start and the
integration are per point anyway. (A sweep over several interferences or speeds solves them
jointly and warm-started, which changes k_r in its last digits and so, where the motion is
chaotic, the trajectory.) The numbers are therefore the same whatever the batching, the order
or the number of workers, bit for bit on one kind of CPU.

**Per point:** ``n_rev`` revolutions from the static equilibrium (or the bore centre), the first
``n_skip`` discarded; the maximum |x_r|, |y_r| (from the bore centre, the paper's "maximum
amplitude" with the gravity sag in y) and peak-to-peak over the rest, and the motion class of
the once-per-revolution section (``analysis.classify``). **1X:** once-per-revolution samples
alias 1X to DC, so the trajectory is continued from the last section state (at the unbalance
angle 0 mod 2 pi, so the continuation is exact) for ``tail_revs`` more revolutions sampled
>= ``samples_per_rev`` times per revolution, rounded up to a whole number of the motion's
period (period-n: a multiple of n revolutions), and the 1X amplitude is the least-squares fit
of ``analysis.harmonic_fit`` over whole revolutions: exact for a periodic motion (the
sub-harmonics k/n are orthogonal to 1X over n revolutions), the 1X content of the window
otherwise.
"""

from __future__ import annotations

import hashlib
import math
import time
from dataclasses import asdict, dataclass

import numba
import numpy as np

from ...core import analysis as an
from ...core import dynamics as dyn
from ...core.params import validate_inputs
from ...core.rotor import rotor_model
from .grid import point_key

# rough cost model for batching (this machine: ~5 M RK4 steps/s per core)
STEPS_PER_CORE_SECOND = 5e6
POINT_OVERHEAD_S = 0.004          # systems, equilibrium, table fill, classification per point
DEFAULT_BATCH_SECONDS = 4.0       # estimated single-core seconds of work per batch (task)
MIN_BATCH_SECONDS = 0.5

COLUMNS = ('speed_rpm', 'clearance_um', 'interference_um', 'motion', 'period', 'unsure',
           'status', 'max_abs_x_um', 'max_abs_y_um', 'p2p_x_um', 'p2p_y_um', 'zero_peak_x_um',
           'zero_peak_y_um', 'amp_1x_x_um', 'amp_1x_y_um', 'tail_revs')


@dataclass(frozen=True)
class Settings:
    """What each point's numbers depend on besides the model and the point (SI where units)."""

    n_rev: int = 300              # revolutions per point
    n_skip: int = 200             # revolutions discarded as the transient
    start: str = 'equilibrium'    # or 'centre'
    dt: float = 1e-5              # RK4 step, s
    tail_revs: int = 8            # revolutions recorded after the section for the 1X fit
    samples_per_rev: int = 100    # at least this many samples per revolution in the tail
    rotor: str = 'lumped'         # rotor model ('lumped', the paper's, or 'flexible')
    probe_station: str = ''       # where the amplitudes are read ('' = the model's probe)
    integrator: str = 'auto'      # 'auto' (the model's default), 'exponential' or 'rk4'

    def __post_init__(self):
        if not (isinstance(self.n_rev, int) and isinstance(self.n_skip, int)):
            raise ValueError(f'--revs={self.n_rev!r} and --transient-revs={self.n_skip!r} must '
                             'be integers')
        if self.n_skip < 0:
            raise ValueError(f'--transient-revs={self.n_skip}: must be >= 0')
        need = 2 * an.MAX_PERIOD + 2
        if self.n_rev - self.n_skip < need:
            raise ValueError(f'--revs={self.n_rev} with --transient-revs={self.n_skip} leaves '
                             f'{self.n_rev - self.n_skip} section points: allowed --revs - '
                             f'--transient-revs >= {need}')
        if not 1 <= self.tail_revs <= 64:
            raise ValueError(f'--tail-revs={self.tail_revs}: allowed 1 to 64')
        if not 16 <= self.samples_per_rev <= 10000:
            raise ValueError(f'samples_per_rev={self.samples_per_rev}: allowed 16 to 10000')
        if self.start not in dyn.START_MODES:
            raise ValueError(f'--start={self.start!r}: allowed {", ".join(dyn.START_MODES)}')
        if not (isinstance(self.dt, float) and 0 < self.dt <= 1e-4):
            raise ValueError(f'--step-s={self.dt!r}: allowed above 0 to 1e-4 s')
        rotor_model(self.rotor, integrator=self.integrator).station(   # names the allowed
            self.probe_station or None)

    def as_dict(self) -> dict:
        return asdict(self)


# --- one batch ----------------------------------------------------------------------------------
def evaluate_batch(model, points, settings: Settings, threads=None) -> list:
    """Rows (dicts, see COLUMNS; um) for ``points`` [(speed_rpm, clearance_um, interference_um)].

    This is the task function of both paths. ``threads``: numba threads (None: all cores).
    """
    cells = {}
    for p in points:
        n, c, i = point_key(p)
        cells.setdefault((n, i), []).append(c)
    rows = []
    rotor = rotor_model(settings.rotor, model, settings.integrator)
    station = settings.probe_station or None
    for (n, i), cs in cells.items():
        ops = [validate_inputs(n, c, i) for c in cs]
        res = an.sweep(model, ops, n_rev=settings.n_rev, n_skip=settings.n_skip,
                       start=settings.start, dt=settings.dt, threads=threads, rotor=rotor,
                       station=station)
        amp_1x, tails = one_x(model, ops, res, settings, threads, rotor)
        for k, c in enumerate(cs):
            rows.append(_row(n, c, i, res, k, amp_1x[k], tails[k]))
    return rows


def _row(n, c, i, res, k, amp_1x, tail):
    m = res.motions[k]
    ok = res.status[k] == dyn.STATUS_OK and m is not None
    j = res.probe_index
    ext = res.extrema[k][:, j:j + 2] * 1e6                  # the probe's x, y
    return {'speed_rpm': n, 'clearance_um': c, 'interference_um': i,
            'motion': m.kind if ok else 'diverged',
            'period': m.period if ok else None,
            'unsure': bool(m.unsure) if ok else True,
            'status': int(res.status[k]),
            'max_abs_x_um': float(max(abs(ext[0, 0]), abs(ext[1, 0]))) if ok else math.nan,
            'max_abs_y_um': float(max(abs(ext[0, 1]), abs(ext[1, 1]))) if ok else math.nan,
            'p2p_x_um': float(ext[1, 0] - ext[0, 0]) if ok else math.nan,
            'p2p_y_um': float(ext[1, 1] - ext[0, 1]) if ok else math.nan,
            'zero_peak_x_um': float(res.zero_peak('x')[k]) * 1e6 if ok else math.nan,
            'zero_peak_y_um': float(res.zero_peak('y')[k]) * 1e6 if ok else math.nan,
            'amp_1x_x_um': float(amp_1x[0]) * 1e6, 'amp_1x_y_um': float(amp_1x[1]) * 1e6,
            'tail_revs': int(tail)}


def tail_revolutions(motion, tail_revs: int) -> int:
    """Revolutions of the 1X window: ``tail_revs`` rounded up to a multiple of the period."""
    if motion is None:
        return 0
    p = motion.period or 1
    return p * math.ceil(tail_revs / p)


def one_x(model, ops, res, settings: Settings, threads=None, rotor=None):
    """(amplitudes (S, 2) m of 1X at the probe; tail revolutions (S,)) continuing each case of
    ``res`` from its last section state. NaN where the run or its continuation failed."""
    rotor = (rotor_model(settings.rotor, model, settings.integrator) if rotor is None
             else rotor)
    S = len(ops)
    systems = rotor.build_many(model, ops, tables=False)      # the same systems as the sweep's
    omegas = np.array([op.speed for op in ops])
    tails = np.array([tail_revolutions(m, settings.tail_revs) if res.status[k] == 0 else 0
                      for k, m in enumerate(res.motions)], dtype=np.int64)
    steps_per_rev = 2 * math.pi / omegas / settings.dt
    strides = np.maximum(1, np.floor(steps_per_rev / settings.samples_per_rev)).astype(np.int64)
    nsteps = np.where(tails > 0, np.ceil(tails * steps_per_rev).astype(np.int64) + strides, 0)
    rows = nsteps // strides
    out, status = rotor.continue_cases(systems, np.ascontiguousarray(res.sections[:, -1, :]),
                                       settings.dt, nsteps, strides, threads)
    amp = np.full((S, 2), math.nan)
    for k in range(S):
        if status[k] != dyn.STATUS_OK:
            continue
        fs = 1.0 / (settings.dt * strides[k])
        f_rot = omegas[k] / (2 * math.pi)
        xy = rotor.probe(out[k, :rows[k]], settings.probe_station or None)
        for j in (0, 1):
            amp[k, j] = an.harmonic_fit(xy[:, j], fs, f_rot, [1.0])[1.0][0]
    return amp, tails


# --- batching -----------------------------------------------------------------------------------
def point_cost(point, settings: Settings) -> float:
    """Estimated single-core seconds of one point."""
    n = point[0]
    revs = settings.n_rev + settings.tail_revs
    return revs * 60.0 / n / settings.dt / STEPS_PER_CORE_SECOND + POINT_OVERHEAD_S


def make_batches(points, settings: Settings, batch_seconds: float = DEFAULT_BATCH_SECONDS,
                 workers: int = 1) -> list:
    """Cut ``points`` into batches of about ``batch_seconds`` of single-core work.

    Points of one (speed, interference) cell stay together (one sweep each, all cores busy)
    unless the cell alone is more than twice the target; the batches come out costliest first
    (the slow low-speed cells start early, the cheap ones fill in at the end). With ``workers``
    > 1 the target shrinks so that there are at least 4 batches per worker (this shrinking stops
    at MIN_BATCH_SECONDS). The batching never changes a number, only the scheduling.
    """
    if not batch_seconds > 0:
        raise ValueError(f'--batch-seconds={batch_seconds!r} must be > 0')
    cells = {}
    for p in points:
        k = point_key(p)
        cells.setdefault((k[0], k[2]), []).append(k)
    if not cells:
        return []
    cost = {key: sum(point_cost(p, settings) for p in pts) for key, pts in cells.items()}
    total = sum(cost.values())
    target = batch_seconds
    if workers > 1:
        target = min(batch_seconds, max(MIN_BATCH_SECONDS, total / (4 * workers)))
    pieces = []
    for key in sorted(cells, key=lambda k: (-cost[k], k)):
        pts = cells[key]
        n_parts = max(1, int(cost[key] // target)) if cost[key] > 2 * target else 1
        n_parts = min(n_parts, len(pts))
        for part in np.array_split(np.arange(len(pts)), n_parts):
            pieces.append(([pts[j] for j in part], cost[key] * len(part) / len(pts)))
    batches, cur, cur_cost = [], [], 0.0
    for pts, c in pieces:
        cur += pts
        cur_cost += c
        if cur_cost >= target:
            batches.append(cur)
            cur, cur_cost = [], 0.0
    if cur:
        batches.append(cur)
    return batches


def batch_id(points) -> str:
    """A short stable name of a batch from its points."""
    h = hashlib.sha1(repr(sorted(point_key(p) for p in points)).encode()).hexdigest()
    return h[:16]


# --- running ------------------------------------------------------------------------------------
@dataclass
class RunStats:
    points: int = 0            # in the grid
    reused: int = 0            # found finished in the store
    computed: int = 0          # computed by this run
    batches: int = 0           # submitted by this run
    wall_s: float = 0.0
    where: str = 'local'
    workers: int = 0

    @property
    def points_per_s(self):
        """Computed points per wall second (None when nothing was computed)."""
        return self.computed / self.wall_s if self.wall_s > 0 and self.computed else None

    def as_dict(self) -> dict:
        d = asdict(self)
        d['points_per_s'] = self.points_per_s
        return d


def run_design(model, grid, settings: Settings, store, scheduler=None, client=None,
               threads=None, batch_seconds: float = DEFAULT_BATCH_SECONDS, progress=None,
               timeout_s: float = 30.0) -> RunStats:
    """Compute every grid point not yet in ``store``; write each finished batch to it.

    ``scheduler``: 'tcp://host:port' of a running Dask scheduler, or ``client``: an existing
    ``distributed.Client``; neither: the local cores. ``threads``: numba threads per batch
    (default: all cores locally, 1 per task on a cluster: start workers with
    ``--nthreads 1`` and one worker per core). ``progress(n)`` is called with the number of
    points of each finished batch (it may raise, e.g. KeyboardInterrupt, to stop the run; what
    was written stays).
    """
    t0 = time.perf_counter()
    done = store.load()
    points = grid.points()
    pending = [p for p in points if point_key(p) not in done]
    stats = RunStats(points=len(points), reused=len(points) - len(pending))
    if not pending:
        return stats
    if scheduler is None and client is None:
        batches = make_batches(pending, settings, batch_seconds)
        stats.batches = len(batches)
        stats.workers = numba.get_num_threads() if not threads else int(threads)
        for b in batches:
            rows = evaluate_batch(model, b, settings, threads)
            store.write_batch(rows)
            stats.computed += len(rows)
            stats.wall_s = time.perf_counter() - t0
            if progress:
                progress(len(rows))
        return stats
    return _run_dask(model, pending, settings, store, scheduler, client, threads,
                     batch_seconds, progress, timeout_s, stats, t0)


def _run_dask(model, pending, settings, store, scheduler, client, threads, batch_seconds,
              progress, timeout_s, stats, t0):
    try:
        from distributed import Client, as_completed
    except ImportError as e:          # pragma: no cover - dask is a requirement
        raise ValueError(f'--scheduler needs dask.distributed: {e}') from None
    own = client is None
    if own:
        if not isinstance(scheduler, str) or '://' not in scheduler:
            raise ValueError(f'--scheduler={scheduler!r}: give the address as tcp://host:port')
        try:
            client = Client(scheduler, timeout=timeout_s, set_as_default=False)
        except (OSError, TimeoutError) as e:
            raise ValueError(f'--scheduler={scheduler}: cannot connect ({e})') from None
    futures = []
    try:
        info = client.scheduler_info()
        workers = info.get('workers', {})
        n_threads = sum(w.get('nthreads', 1) for w in workers.values()) or 1
        stats.where = str(getattr(client, 'scheduler', None) and client.scheduler.address)
        stats.workers = len(workers)
        batches = make_batches(pending, settings, batch_seconds, workers=n_threads)
        stats.batches = len(batches)
        task_threads = int(threads) if threads else 1
        prefix = f'fit-design-{store.digest[:10]}'
        futures = [client.submit(evaluate_batch, model, b, settings, task_threads,
                                 key=f'{prefix}-{batch_id(b)}', pure=False) for b in batches]
        for fut in as_completed(futures, loop=client.loop):
            rows = fut.result()
            store.write_batch(rows)
            stats.computed += len(rows)
            stats.wall_s = time.perf_counter() - t0
            fut.release()
            if progress:
                progress(len(rows))
    finally:
        for f in futures:
            if not f.done():
                f.cancel()
        if own:
            client.close()
    stats.wall_s = time.perf_counter() - t0
    return stats


__all__ = ['Settings', 'RunStats', 'COLUMNS', 'evaluate_batch', 'make_batches', 'run_design',
           'one_x', 'tail_revolutions', 'point_cost', 'batch_id']
