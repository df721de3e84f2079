"""spindle-sim simulate --out: the node's recording made headless, read back independently."""

import json

import numpy as np
import pytest
import yaml

from spindle_sim.cli import main
from spindle_sim.core import dynamics as dy
from spindle_sim.core.params import validate_inputs
from spindle_sim.interface import TOPICS

from bags import read_bag

TYPES = {t.absolute: t.type for t in TOPICS}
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
    system = dy.build_system(model, validate_inputs(10000, 4, 10))
    tr = dy.simulate(system, 1.2)
    np.testing.assert_allclose(x, tr.position('x_r') - tr.y_eq[0], rtol=0, atol=1e-13)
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
