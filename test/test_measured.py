"""Measured data: the median-averaging filter, 1X estimates, analyze and compare commands."""

import json
import math

import numpy as np
import pytest

from spindle_sim.cli import main
from spindle_sim.core.signals import (compare_summaries, estimate_rotation_frequency,
                                      median_average_filter, signal_summary)

FS = 1e5
F_ROT = 10000 / 60


def _signal(n=50000, a1=3e-6, a2=0.5e-6, offset=-4e-6, noise=0.0, seed=0):
    t = np.arange(n) / FS
    rng = np.random.default_rng(seed)
    x = (a1 * np.cos(2 * math.pi * F_ROT * t) + a2 * np.cos(4 * math.pi * F_ROT * t + 1)
         + offset + noise * rng.standard_normal(n))
    y = 0.5 * a1 * np.sin(2 * math.pi * F_ROT * t) + offset
    return t, x, y


def test_median_average_filter_drops_spikes_and_keeps_smooth_signals():
    t, x, _ = _signal(2000)
    spiky = x.copy()
    spiky[::97] += 50e-6                                # isolated speckle dropouts
    f = median_average_filter(spiky, 5)
    assert np.max(np.abs(f - x)) < 0.01 * np.ptp(x)
    assert np.array_equal(median_average_filter(x, 1), x)
    const = np.full(50, 2.0)
    assert np.allclose(median_average_filter(const, 7), 2.0)
    for bad in (4, 0, -3, 2.5):
        with pytest.raises(ValueError, match='filter_window'):
            median_average_filter(x, bad)


def test_rotation_frequency_estimate():
    _, x, _ = _signal(30000, noise=0.2e-6)
    assert estimate_rotation_frequency(x, FS) == pytest.approx(F_ROT, abs=0.2)


def test_summary_and_errors():
    _, x, y = _signal()
    s = signal_summary(x, y, FS, F_ROT, filter_window=1)
    assert s['x']['harmonics'][1.0] == pytest.approx(3e-6, rel=1e-6)
    assert s['x']['harmonics'][2.0] == pytest.approx(0.5e-6, rel=1e-5)
    assert s['y']['range'] == pytest.approx(3e-6, rel=1e-3)
    _, x2, y2 = _signal(a1=3.3e-6)
    m = signal_summary(x2, y2, FS, F_ROT, filter_window=1)
    e = compare_summaries(s, m)
    assert e['1X_x']['pct_error'] == pytest.approx(100 * (3 - 3.3) / 3.3, rel=1e-4)
    assert e['1X_x']['abs_error'] == pytest.approx(-0.3e-6, rel=1e-4)
    assert e['max_abs_pct_error'] >= abs(e['1X_x']['pct_error'])


def _write_csv(path, t, x, y, unit='um', header_lines=3):
    scale = {'um': 1e6, 'mm': 1e3, 'm': 1.0}[unit]
    with open(path, 'w') as f:
        for k in range(header_lines):
            f.write(f'"Recorder export line {k}"\n')
        f.write(f'"Time[s]","CH1[{unit}]","CH2[{unit}]"\n')
        for row in zip(t, x * scale, y * scale):
            f.write(','.join(f'{v:.9g}' for v in row) + '\n')


def test_analyze_csv(tmp_path, capsys):
    t, x, y = _signal(20000)
    p = tmp_path / 'meas.csv'
    _write_csv(p, t, x, y)
    assert main(['analyze', str(p), '--json', '--filter-window', '1']) == 0
    out = json.loads(capsys.readouterr().out)['files'][0]
    assert out['speed_source'] == 'estimated from the spectrum'
    assert out['speed_rpm'] == pytest.approx(10000, abs=10)
    assert out['x']['harmonics_um']['1X'] == pytest.approx(3.0, rel=1e-3)
    assert main(['analyze', str(p), '--speed-rpm', '10000', '--json',
                 '--output', str(tmp_path / 'a.png')]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out['files'][0]['speed_source'] == 'given'
    assert (tmp_path / 'a.png').stat().st_size > 1000


def test_broken_csv_names_file_and_line(tmp_path, capsys):
    t, x, y = _signal(200)
    p = tmp_path / 'bad.csv'
    _write_csv(p, t, x, y)
    lines = p.read_text().splitlines()
    lines[50] = lines[50].split(',')[0] + ',nan,1.0'
    p.write_text('\n'.join(lines) + '\n')
    assert main(['analyze', str(p)]) == 2
    err = capsys.readouterr().err
    assert 'bad.csv:51:' in err and 'CH1' in err


def _sim_mcap(path, t, x, y):
    from spindle_sim.io.cdr import displacement_cloud
    from spindle_sim.io.mcap_writer import QOS_SENSOR_DATA, BagWriter
    with BagWriter(str(path)) as w:
        w.add_topic('/vibrometer/displacement', 'sensor_msgs/msg/PointCloud2', QOS_SENSOR_DATA)
        for a in range(0, len(t), 1000):
            stamp = int(round(t[a] * 1e9))
            w.write_msg('/vibrometer/displacement',
                        displacement_cloud(stamp, x[a:a + 1000], y[a:a + 1000], sample_rate=FS),
                        stamp)


def test_compare_mcap_against_csv(tmp_path, capsys):
    t, x, y = _signal(30000)
    _sim_mcap(tmp_path / 'sim.mcap', t, x, y)
    t2, x2, y2 = _signal(30000, a1=3.3e-6, noise=0.05e-6, offset=12e-6)
    _write_csv(tmp_path / 'meas.csv', t2, x2, y2, unit='mm')
    assert main(['compare', str(tmp_path / 'sim.mcap'), str(tmp_path / 'meas.csv'),
                 '--speed-rpm', '10000', '--json', '--output', str(tmp_path / 'c.png')]) == 0
    out = json.loads(capsys.readouterr().out)
    e = out['pairs'][0]['errors']
    assert e['1X_x']['pct_error'] == pytest.approx(-9.09, abs=0.3)
    assert e['1X_x']['sim_um'] == pytest.approx(3.0, rel=1e-3)
    assert out['pairs'][0]['sim']['samples'] == 30000
    assert main(['compare', str(tmp_path / 'sim.mcap')]) == 2
    assert 'pairs' in capsys.readouterr().err


def test_analyze_and_compare_of_a_truncated_recording_pick_the_displacement_topic(tmp_path,
                                                                                   capsys):
    """Issue 13: a cut-off recording of ours (displacement + spectrum + diagnostics) is used up to
    the damage with the displacement topic chosen by default, as for a complete file."""
    from spindle_sim.io.cdr import displacement_cloud, spectrum_array
    from spindle_sim.io.mcap_writer import QOS_SENSOR_DATA, BagWriter
    t, x, y = _signal(30000)
    full = tmp_path / 'full.mcap'
    with BagWriter(str(full), chunk_size=64 * 1024) as w:
        w.add_topic('/vibrometer/displacement', 'sensor_msgs/msg/PointCloud2', QOS_SENSOR_DATA)
        w.add_topic('/vibrometer/spectrum', 'std_msgs/msg/Float64MultiArray')
        for a in range(0, len(t), 1000):
            stamp = int(round(t[a] * 1e9))
            w.write_msg('/vibrometer/displacement',
                        displacement_cloud(stamp, x[a:a + 1000], y[a:a + 1000], sample_rate=FS),
                        stamp)
            w.write_msg('/vibrometer/spectrum', spectrum_array(np.abs(x[a:a + 64])), stamp)
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(full.read_bytes()[:int(full.stat().st_size * 0.7)])
    capsys.readouterr()
    assert main(['analyze', str(cut), '--speed-rpm', '10000', '--json']) == 0
    doc = json.loads(capsys.readouterr().out)
    assert 16 < doc['files'][0]['samples'] < 30000
    assert main(['compare', str(cut), str(full), '--speed-rpm', '10000', '--json',
                 '--output', str(tmp_path / 'c.png')]) == 0
    out = json.loads(capsys.readouterr().out)
    assert 16 < out['pairs'][0]['sim']['samples'] < 30000
