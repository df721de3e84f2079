"""spindle-sim simulate --out: the node's recording made headless, read back independently."""

import json

import numpy as np
import pytest
import yaml

from spindle_sim.cli import main
from spindle_sim.core.params import validate_inputs
from spindle_sim.core.rotor import rotor_model
from spindle_sim.interface import SCENARIO_KEYS, TOPICS

from bags import read_bag

# (scenario/events only in recordings of a scenario)
TYPES = {t.absolute: t.type for t in TOPICS if t.key not in SCENARIO_KEYS}
QOS = {t.absolute: t.qos for t in TOPICS}


def test_headless_file_matches_the_model_and_the_node_layout(tmp_path, capsys, model):
    path = tmp_path / 'run.mcap'
    assert main(['simulate', '--speed-rpm', '10000', '--clearance-um', '4', '--interference-um',
                 '10', '--duration-s', '1.2', '--out', str(path), '--ideal-vibrometer',
                 '--json']) == 0
    out = json.loads(capsys.readouterr().out)
    assert out['messages']['/vibrometer/displacement'] == 120
    assert out['messages']['/clock'] == 120 and out['messages']['/diagnostics'] == 1
    # rosbags: every sample, contiguous, equal to the core's trajectory (ideal vibrometer)
    bag = read_bag(path)
    assert bag.types == TYPES
    for topic, text in bag.qos.items():
        if isinstance(text, str):
            assert yaml.safe_load(text)[0]['reliability'] == QOS[topic].reliability
    ends = bag.ns[999::1000]
    assert list(ends) == bag.log_ns                 # logged when its last sample exists
    ns, x = bag.ns, bag.xy[0]
    assert ns[0] == 10000 and np.all(np.diff(ns) == 10000) and x.size == 120000
    rotor = rotor_model(out['rotor_model'])                 # the default: the flexible rotor
    op = validate_inputs(10000, 4, 10)
    system = rotor.build(model, op)
    rest = rotor.equilibrium(system)
    states = np.empty((120000, rotor.n_state))
    y = rest.copy()
    assert rotor.integrate(y, 1e-5, len(states), 0.0, op.speed, 0.0, system, states, 1)[0] == 0
    np.testing.assert_allclose(x, rotor.probe(states)[:, 0] - rotor.probe(rest[None])[0, 0],
                               rtol=0, atol=1e-13)
    # mcap + mcap-ros2-support read it too, and the analysis finds the recorded speed
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    with open(path, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        spectra = [d for _, _, _, d in reader.iter_decoded_messages(
            topics=['/vibrometer/spectrum'])]
    assert spectra and spectra[0].layout.dim[1].label.startswith('bin_hz=')
    assert main(['analyze', str(path), '--json']) == 0
    a = json.loads(capsys.readouterr().out)['files'][0]
    assert a['speed_source'] == 'recording' and a['speed_rpm'] == pytest.approx(10000)


def test_headless_refuses_bad_requests(tmp_path, capsys):
    assert main(['simulate', '--speed-rpm', '0', '--out', str(tmp_path / 'x.mcap')]) == 2
    assert 'speed_rpm must be > 0' in capsys.readouterr().err
    assert main(['simulate', '--out', '/proc/nowhere/x.mcap', '--duration-s', '0.1']) != 0


def test_short_recording_still_carries_the_speed(tmp_path, capsys):
    path = tmp_path / 'short.mcap'
    assert main(['simulate', '--speed-rpm', '10000', '--duration-s', '0.3', '--out',
                 str(path), '--json']) == 0
    assert json.loads(capsys.readouterr().out)['messages']['/diagnostics'] == 1
    assert main(['analyze', str(path), '--json']) == 0
    a = json.loads(capsys.readouterr().out)['files'][0]
    assert a['speed_source'] == 'recording' and a['speed_rpm'] == pytest.approx(10000)


def test_headless_never_overwrites_and_a_signal_finalizes_the_file(tmp_path, capsys):
    import os
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    from spindle_sim.io.mcap_reader import BagReader
    path = tmp_path / 'r.mcap'
    path.write_bytes(b'precious')
    assert main(['simulate', '--duration-s', '0.05', '--out', str(path)]) == 1
    assert 'exists' in capsys.readouterr().err and path.read_bytes() == b'precious'
    assert main(['simulate', '--duration-s', '0.05', '--out', str(path), '--force']) == 0
    assert main(['simulate', '--duration-s', '1e9', '--out', str(tmp_path / 'x.mcap')]) == 2
    assert main(['simulate', '--duration-s', '0.05', '--force']) == 2     # --force needs --out
    root = Path(__file__).resolve().parents[1]
    for sig, code in ((signal.SIGINT, 130), (signal.SIGTERM, 143)):
        out = tmp_path / f'{sig.name}.mcap'
        proc = subprocess.Popen([sys.executable, '-m', 'spindle_sim.cli', 'simulate',
                                 '--duration-s', '600', '--out', str(out)],
                                env=dict(os.environ, PYTHONPATH=str(root)),
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        end = time.monotonic() + 120
        while time.monotonic() < end and not (out.exists() and out.stat().st_size > 2e6):
            time.sleep(0.05)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == code, err
        assert 'Traceback' not in err and f'stopped by {sig.name}' in err
        with BagReader(out) as r:
            assert r.status.complete                      # summary and indexes written
            assert sum(1 for _ in r.messages('/vibrometer/displacement', raw=True)) > 10
