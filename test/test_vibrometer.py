"""The laser-vibrometer model and the streaming decimator (spindle_sim.core.vibrometer)."""

import math
from dataclasses import replace

import numpy as np
import pytest

from spindle_sim.core.analysis import amplitude_spectrum, harmonic_fit
from spindle_sim.core.vibrometer import Decimator, Vibrometer, VibrometerConfig

FS = 100e3


def signal(n, f_rot=100.0, seed=1):
    """True displacement (x, y) m with a 1X orbit and some broadband motion, and the angle."""
    t = np.arange(1, n + 1) / FS
    angle = 2 * math.pi * f_rot * t
    rng = np.random.default_rng(seed)
    x = 0.7e-6 * np.cos(angle + 0.3) + 0.05e-6 * rng.standard_normal(n)
    y = 0.2e-6 * np.sin(angle + 0.3) + 0.05e-6 * rng.standard_normal(n)
    return x, y, angle


def run_blocks(vib, x, y, angle, sizes):
    out, a = [], 0
    for s in sizes:
        out.append(vib.process(x[a:a + s], y[a:a + s], angle[a:a + s]))
        a += s
    assert a == x.size
    return np.concatenate(out, axis=1)


def test_ideal_is_identity():
    x, y, angle = signal(5000)
    m = Vibrometer(VibrometerConfig().ideal()).process(x, y, angle)
    assert np.array_equal(m[0], x) and np.array_equal(m[1], y)


@pytest.mark.parametrize('config', [VibrometerConfig(),
                                    VibrometerConfig(bandwidth=400.0, filter_order=6, seed=7),
                                    replace(VibrometerConfig(), range=0.5e-6)])
def test_blocks_concatenate_exactly(config):
    """Filter state, noise sequence and angle-locked parts carry over block boundaries."""
    x, y, angle = signal(20000)
    whole = Vibrometer(config).process(x, y, angle)
    rng = np.random.default_rng(3)
    sizes = [int(s) for s in rng.integers(1, 900, size=20)]
    sizes.append(x.size - sum(sizes))
    assert sizes[-1] > 0
    blocks = run_blocks(Vibrometer(config), x, y, angle, sizes)
    assert np.array_equal(whole, blocks)
    assert np.array_equal(whole, run_blocks(Vibrometer(config), x, y, angle, [1000] * 20))


def test_runout_and_speckle_land_on_1x_and_harmonics():
    c = replace(VibrometerConfig().ideal(), enable_runout=True, enable_speckle=True)
    n = 100000                                  # 1 s, 100 revolutions
    zero = np.zeros(n)
    _, _, angle = signal(n)
    m = Vibrometer(c).process(zero, zero, angle)
    orders = list(range(1, c.harmonics + 2))
    fx = harmonic_fit(m[0], FS, 100.0, orders)
    fy = harmonic_fit(m[1], FS, 100.0, orders)
    # runout (a circle: same amplitude in x and y, 90 degrees apart) plus speckle at 1X
    rx = Vibrometer(replace(c, enable_speckle=False)).process(zero, zero, angle)
    ax = harmonic_fit(rx[0], FS, 100.0, [1])[1.0]
    ay = harmonic_fit(rx[1], FS, 100.0, [1])[1.0]
    assert ax[0] == pytest.approx(c.runout, rel=1e-9)
    assert ay[0] == pytest.approx(c.runout, rel=1e-9)
    assert (ax[1] - ay[1]) % (2 * math.pi) == pytest.approx(math.pi / 2, abs=1e-9)
    for h in range(2, c.harmonics + 1):        # speckle only above 1X: speckle / h
        assert fx[h][0] == pytest.approx(c.speckle / h, rel=1e-6)
        assert fy[h][0] == pytest.approx(c.speckle / h, rel=1e-6)
    assert fx[c.harmonics + 1][0] < 1e-15      # nothing beyond the last order
    # the table the node uses agrees with the direct sum
    v = Vibrometer(c)
    a = np.random.default_rng(0).uniform(-50, 5e4, 4000)
    assert np.max(np.abs(v.phase_locked(a) - v.phase_locked_exact(a))) < 1e-13


def test_noise_density_and_lowpass():
    n = 400000
    zero = np.zeros(n)
    angle = np.zeros(n)
    c = replace(VibrometerConfig().ideal(), enable_noise=True)
    raw = Vibrometer(c).process(zero, zero, angle)
    assert np.std(raw) == pytest.approx(c.noise_density * math.sqrt(FS / 2), rel=0.01)
    # one-sided amplitude spectral density from a Welch-like average: flat at noise_density
    seg = raw[0].reshape(-1, 4000)
    psd = np.mean(np.abs(np.fft.rfft(seg, axis=1)) ** 2, axis=0) * 2 / (FS * 4000)
    assert np.sqrt(np.median(psd[1:-1])) == pytest.approx(c.noise_density, rel=0.05)
    # after the Butterworth low-pass: noise bandwidth fc (pi / 2n) / sin(pi / 2n)
    lp = Vibrometer(replace(c, enable_lowpass=True)).process(zero, zero, angle)
    k = math.pi / (2 * c.filter_order)
    assert np.std(lp[0]) == pytest.approx(c.noise_density * math.sqrt(c.bandwidth * k /
                                                                      math.sin(k)), rel=0.03)


def test_lowpass_minus_3db_at_bandwidth():
    c = replace(VibrometerConfig().ideal(), enable_lowpass=True)
    n = 20000
    t = np.arange(n) / FS
    for f, gain in ((c.bandwidth, 1 / math.sqrt(2)), (100.0, 1.0)):
        x = np.sin(2 * math.pi * f * t)
        m = Vibrometer(c).process(x, x, np.zeros(n))
        _, amp = amplitude_spectrum(m[0][5000:], FS, 'flattop')
        assert amp.max() == pytest.approx(gain, rel=2e-3)


def test_quantization_and_clipping():
    c = replace(VibrometerConfig().ideal(), enable_quantization=True, enable_clipping=True,
                resolution=1e-9, range=1e-6)
    x, y, angle = signal(10000)
    x = x * 3                                   # 2.1 um peaks: beyond the 1 um range
    v = Vibrometer(c)
    m = v.process(x, y, angle)
    steps = m / c.resolution
    assert np.max(np.abs(steps - np.round(steps))) < 1e-6
    assert np.max(np.abs(m)) <= c.range
    assert v.clipped == np.count_nonzero(np.abs(np.round(x / 1e-9) * 1e-9) > c.range) > 0
    inside = np.abs(x) < 0.9e-6
    assert np.max(np.abs(m[0][inside] - x[inside])) <= 0.5e-9 + 1e-18


def test_seeded_and_switchable():
    x, y, angle = signal(5000)
    a = Vibrometer(VibrometerConfig(seed=5)).process(x, y, angle)
    b = Vibrometer(VibrometerConfig(seed=5)).process(x, y, angle)
    c = Vibrometer(VibrometerConfig(seed=6)).process(x, y, angle)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    v = Vibrometer(VibrometerConfig(seed=5))
    v.process(x, y, angle)
    v.reset()
    assert np.array_equal(v.process(x, y, angle), a)
    for part in ('runout', 'speckle', 'noise', 'lowpass', 'quantization', 'clipping'):
        off = Vibrometer(replace(VibrometerConfig(seed=5), **{f'enable_{part}': False}))
        big = 100                   # 70 um peaks: the 50 um range clips
        assert not np.array_equal(off.process(x * big, y * big, angle),
                                  Vibrometer(VibrometerConfig(seed=5)).process(
                                      x * big, y * big, angle)), part


def test_reconfigured_keeps_filter_state():
    x, y, angle = signal(6000)
    c = VibrometerConfig()
    whole = Vibrometer(c).process(x, y, angle)
    v = Vibrometer(c)
    first = v.process(x[:3000], y[:3000], angle[:3000])
    v = v.reconfigured(replace(c, runout=c.runout))           # same settings: seamless
    second = v.process(x[3000:], y[3000:], angle[3000:])
    assert np.array_equal(np.concatenate([first, second], axis=1), whole)


@pytest.mark.parametrize('name, value', [('bandwidth', 60e3), ('runout', -1e-6),
                                         ('harmonics', 0), ('range', 0.0)])
def test_invalid_settings_name_the_setting(name, value):
    with pytest.raises(ValueError, match=name):
        Vibrometer(replace(VibrometerConfig(), **{name: value}))


# --- decimation ---------------------------------------------------------------------------
def decimate_blocks(d, x, sizes):
    ks, vals, a = [], [], 0
    for s in sizes:
        k, v = d.process(x[:, a:a + s])
        ks.append(k)
        vals.append(v)
        a += s
    return np.concatenate(ks), np.concatenate(vals, axis=1)


@pytest.mark.parametrize('factor', [100, 7, 1, 50])
def test_decimator_blocks_concatenate_exactly(factor):
    x = np.random.default_rng(2).standard_normal((2, 30000))
    k1, v1 = Decimator(factor, FS, first_index=1).process(x)
    k2, v2 = decimate_blocks(Decimator(factor, FS, first_index=1), x,
                             [1, 999, 1000, 4321, 17, 23662])
    assert np.array_equal(k1, k2) and np.array_equal(v1, v2)
    assert np.all(k1 % factor == 0) and np.all(np.diff(k1) == factor)


def _numpy_stage(xb, taps, s0, factor, count):
    """A FIR stage's outputs the numpy way (the definition the compiled stage keeps): each
    window times the taps, summed by np.sum along the row (numpy's pairwise sum)."""
    out = np.empty((xb.shape[0], count))
    item = xb.itemsize
    for ch in range(xb.shape[0]):
        win = np.ndarray((count, taps.size), dtype=xb.dtype, buffer=xb,
                         offset=(ch * xb.shape[1] + s0) * item, strides=(factor * item, item))
        np.sum(win * taps, axis=1, out=out[ch])
    return out


@pytest.mark.parametrize('taps', [1, 5, 8, 9, 55, 127, 128, 129, 251, 257, 1001])
def test_the_compiled_fir_stage_sums_as_numpy_bit_for_bit(taps):
    """fir_decimate against the numpy windows: the same products and numpy's pairwise sum
    (below 8 terms, 8 running sums up to 128, halves above), for tap counts on each side of
    the cuts, values over 12 decades."""
    from spindle_sim.core.readout import fir_decimate
    rng = np.random.default_rng(taps)
    for factor in (1, 5, 10):
        count = 40
        xb = rng.standard_normal((2, taps + factor * count + 3)) * 10.0 ** rng.integers(
            -6, 6, size=(2, taps + factor * count + 3))
        h = rng.standard_normal(taps)
        out = np.empty((2, count))
        fir_decimate(xb, h, 2, factor, count, out)
        ref = _numpy_stage(xb, h, 2, factor, count)
        assert np.array_equal(out, ref)


def test_decimator_is_centred_flat_and_anti_aliased():
    d = Decimator(100, FS, first_index=1)
    n = np.arange(1, 200001)
    fd = FS / 100
    for f, expect in ((37.0, 1.0), (0.4 * fd, 1.0), (0.6 * fd, 0.0), (2.3 * fd, 0.0),
                      (9.95e3, 0.0)):
        x = np.stack([np.sin(2 * np.pi * f * n / FS), np.cos(2 * np.pi * f * n / FS)])
        k, v = Decimator(100, FS, first_index=1).process(x)
        sel = k > 20000
        ref = np.stack([np.sin(2 * np.pi * f * k / FS), np.cos(2 * np.pi * f * k / FS)])
        if expect:       # passband: the decimated sample k equals the input at k (delay gone)
            assert np.max(np.abs(v[:, sel] - ref[:, sel])) < 1e-3
        else:            # stopband: 80 dB down, nothing aliases into the band
            assert np.max(np.abs(v[:, sel])) < 1.2e-4
    assert d.delay > 0
    # output k is available once input k + delay has arrived
    k, _ = Decimator(100, FS, first_index=1).process(np.zeros((2, 100 + d.delay)))
    assert list(k) == [100]


@pytest.mark.parametrize('changes', [
    {}, {'enable_lowpass': False}, {'enable_quantization': False, 'enable_noise': False},
    {'range': 2e-6}, {'enable_runout': False, 'enable_speckle': False}, {'filter_order': 2},
    {'filter_order': 6}, {'bandwidth': 1e3}])
def test_the_fused_chain_gives_the_steps_samples_bit_for_bit(changes):
    """Vibrometer.process (the fused compiled pass where it applies) against process_steps
    (numpy / scipy), block by block over blocks of uneven length, clipping counted alike."""
    cfg = replace(VibrometerConfig(), **changes)
    fused, steps = Vibrometer(cfg), Vibrometer(cfg)
    rng = np.random.default_rng(3)
    t0 = 0
    for n in (1000, 1, 37, 1000, 4096, 500):
        t = (t0 + np.arange(n)) / cfg.sample_rate
        t0 += n
        x = 3e-6 * np.sin(2 * math.pi * 170 * t) + 1e-7 * rng.standard_normal(n)
        y = 3e-6 * np.cos(2 * math.pi * 170 * t) - 5e-7
        angle = 2 * math.pi * 170 * t + 12.0
        a = fused.process(x, y, angle)
        b = steps.process_steps(x, y, angle)
        assert np.array_equal(a, b), changes
        assert fused.clipped == steps.clipped
    assert fused.samples == steps.samples == t0
