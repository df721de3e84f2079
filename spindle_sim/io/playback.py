"""What ``spindle_replay`` republishes, without ROS: (topic, type, time, CDR bytes) in time order.

A recording (MCAP, ours or any rosbag2-style file with CDR messages) is replayed as recorded:
its own topics, types, log times and bytes, QoS read back from each channel's
``offered_qos_profiles``. A measured CSV (or an MCAP holding only a measured float-array /
stamped-vector topic, via ``measured=True``) is turned into the live node's interface:
``/vibrometer/displacement`` PointCloud2 blocks of ``block_samples`` samples (time from the
file, displacement from its first sample's value, as a vibrometer zeroed there) and ``/clock``
once per block.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterator

import numpy as np

from ..interface import FRAME_ID, TOPIC
from . import cdr
from .csv_import import MeasuredSeries, import_csv, import_mcap
from .mcap_reader import BagReader
from .mcap_writer import QOS_DEFAULT, qos_from_yaml

DISPLACEMENT_TOPIC = TOPIC['displacement'].absolute
CLOCK_TOPIC = TOPIC['clock'].absolute


@dataclass(frozen=True)
class TopicInfo:
    topic: str
    type: str
    reliability: str          # 'reliable' | 'best_effort'
    durability: str           # 'volatile' | 'transient_local'
    depth: int


@dataclass(frozen=True)
class Item:
    topic: str
    time_ns: int              # log time (simulated clock of the recording)
    data: bytes               # CDR


def _qos_from_metadata(meta: dict) -> tuple[str, str, int]:
    try:
        p = (qos_from_yaml(meta.get('offered_qos_profiles', '') or '') or [QOS_DEFAULT])[0]
    except ValueError:
        p = QOS_DEFAULT
    return (p.reliability if p.reliability in ('reliable', 'best_effort') else 'reliable',
            p.durability if p.durability in ('volatile', 'transient_local') else 'volatile',
            max(1, p.depth or 10))


class RecordingSource:
    """Every message of an MCAP recording (optionally a subset of topics), in log-time order."""

    def __init__(self, path: str, topics=None):
        self.path = str(path)
        self.wanted = None if not topics else set(topics)
        with BagReader(self.path) as r:
            self.topics = {c.topic: TopicInfo(c.topic, r.type_of(c.id),
                                              *_qos_from_metadata(c.metadata))
                           for c in r.channels.values()
                           if not self.wanted or c.topic in self.wanted}
            stats = r.statistics if self.wanted is None else None
        if not self.topics:
            raise ValueError(f'{self.path}: no topics to replay'
                             + (f' among {sorted(self.wanted)}' if self.wanted else ''))
        self._extent = ((None, None) if not stats else
                        (stats.message_count,
                         (stats.message_end_time - stats.message_start_time) * 1e-9))

    def extent(self) -> tuple[int | None, float | None]:
        """(messages, recorded seconds) from the file's statistics; None where unknown (a topic
        subset, or a file without a summary)."""
        return self._extent

    def items(self) -> Iterator[Item]:
        with BagReader(self.path) as r:
            for m in r.messages(list(self.topics), raw=True):
                yield Item(m.topic, int(m.log_time), bytes(m.data))


class MeasuredSource:
    """A measured series as the live node's displacement blocks and /clock."""

    def __init__(self, series: MeasuredSeries, block_samples: int = 1000):
        if block_samples < 1:
            raise ValueError(f'block_samples={block_samples}: allowed >= 1')
        self.series = series
        self.block = int(block_samples)
        self.topics = {t.absolute: TopicInfo(t.absolute, t.type, t.qos.reliability,
                                             t.qos.durability, t.qos.depth)
                       for t in (TOPIC['displacement'], TOPIC['clock'])}   # as the node offers

    def extent(self) -> tuple[int | None, float | None]:
        """(messages, seconds): a displacement block and a /clock per block."""
        n = self.series.time.size
        return 2 * -(-n // self.block), float(self.series.time[-1] - self.series.time[0])

    def items(self) -> Iterator[Item]:
        s = self.series
        t = s.time - s.time[0]
        x = s.x - s.x[0]
        y = np.zeros_like(x) if s.y is None else s.y - s.y[0]
        for a in range(0, t.size, self.block):
            b = min(a + self.block, t.size)
            stamp = int(round(t[a] * 1e9))
            last = int(round(t[b - 1] * 1e9))       # a block goes out when its last sample is in
            cloud = cdr.displacement_cloud(stamp, x[a:b], y[a:b], t[a:b] - t[a],
                                           frame_id=FRAME_ID)
            yield Item(DISPLACEMENT_TOPIC, last, cdr.encode(None, cloud))
            yield Item(CLOCK_TOPIC, last, cdr.encode(None, cdr.Clock(cdr.Time.from_ns(last))))


def open_source(path: str, topics=None, block_samples: int = 1000, measured: bool = False,
                **import_options):
    """A recording (``.mcap``) or a measured record (``.csv``, or ``.mcap`` with ``measured``)."""
    p = str(path)
    if p.endswith('.mcap') and not measured:
        return RecordingSource(p, topics)
    if topics:
        raise ValueError(f'topics={list(topics)}: a measured record is replayed as '
                         f'{DISPLACEMENT_TOPIC} and {CLOCK_TOPIC}; give no topics')
    series = (import_mcap(p, **{k: v for k, v in import_options.items()
                                if k in ('topic', 'unit', 'scale_um_per_v')})
              if p.endswith('.mcap') else import_csv(p, **import_options))
    return MeasuredSource(series, block_samples)
