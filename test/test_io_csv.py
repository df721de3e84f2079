"""Import of measured vibrometer data: recorder CSV exports and MCAP topics."""

import re
import warnings

import numpy as np
import pytest
from mcap.reader import make_reader

from spindle_sim.io import cdr
from spindle_sim.io.csv_import import MeasuredDataWarning, import_csv, import_mcap
from spindle_sim.io.mcap_reader import TruncatedMcapWarning
from spindle_sim.io.mcap_writer import BagWriter

FS = 100_000.0
N = 64
T = np.arange(N) / FS
X_UM = 3.0 * np.sin(2 * np.pi * 1000.0 * T)
Y_UM = 2.0 * np.cos(2 * np.pi * 1000.0 * T)


def write(tmp_path, name, text, encoding='utf-8'):
    p = tmp_path / name
    p.write_bytes(text.encode(encoding))
    return p


def rows(fmt_t, fmt_v, delim, values, decimal='.', trailing=''):
    out = []
    for t, *vs in values:
        cells = [fmt_t.format(t)] + [fmt_v.format(v) for v in vs]
        if decimal == ',':
            cells = [c.replace('.', ',') for c in cells]
        out.append(delim.join(cells) + trailing)
    return '\n'.join(out) + '\n'


def hioki(volts_x, volts_y, extra_lines=''):
    head = (
        '"File name","WAVE0001.CSV","V1.00"\n"Title comment","spindle run 3"\n'
        '"Start trigger time","\'24-06-11 15:53:03"\n'
        '"CH","CH1","CH2","CH3","LA1"\n"Mode","DC","DC","DC","LOGIC"\n'
        '"Range","500mV","500mV","2V","-"\n"Comment","x probe","y probe","",""\n'
        '"Scaling","Off","Off","Off","-"\n"Ratio"," 1.00000E+00"," 1.00000E+00",'
        '" 1.00000E+00","-"\n"Offset"," 0.00000E+00"," 0.00000E+00"," 0.00000E+00","-"\n'
        '"Time","CH1[V]","CH2[V]","CH3[V]","LA1"\n')
    body = ''.join(f'{t:.9E},{a: .5E},{b: .5E}, 1.00000E-02,1,\n'
                   for t, a, b in zip(T, volts_x, volts_y))
    return head + body + extra_lines


def test_hioki_volts_with_scale(tmp_path):
    scale = 50.0  # um/V
    p = write(tmp_path, 'WAVE0001.CSV', hioki(X_UM / scale, Y_UM / scale))
    m = import_csv(p, scale_um_per_v=scale)
    np.testing.assert_allclose(m.time, T, rtol=0, atol=1e-12)
    np.testing.assert_allclose(m.x, X_UM * 1e-6, rtol=1e-5, atol=1e-11)
    np.testing.assert_allclose(m.y, Y_UM * 1e-6, rtol=1e-5, atol=1e-11)
    assert m.sample_rate == pytest.approx(FS, rel=1e-9)
    assert m.source == str(p)
    assert any('CH3' in n for n in m.notes)  # the third analog channel was left out, said so
    # per-channel scales, columns by name
    m2 = import_csv(p, x_column='CH2', y_column='CH1', scale_um_per_v=(scale, 2 * scale))
    np.testing.assert_allclose(m2.x, Y_UM * 1e-6, rtol=1e-5, atol=1e-11)
    np.testing.assert_allclose(m2.y, 2 * X_UM * 1e-6, rtol=1e-5, atol=1e-11)


@pytest.mark.parametrize('delim, decimal, unit, factor', [
    (',', '.', 'µm', 1e-6), (';', '.', 'mm', 1e-3), ('\t', '.', 'm', 1.0),
    (';', ',', 'um', 1e-6), ('\t', ',', 'mm', 1e-3)])
def test_length_units_and_delimiters(tmp_path, delim, decimal, unit, factor):
    scale = {1e-6: 1.0, 1e-3: 1e-3, 1.0: 1e-6}[factor]
    head = (f'Vibrometer export{delim}v2\nOperator{delim}A. N.\n\n'
            f'Time [s]{delim}X [{unit}]{delim}Y [{unit}]\n')
    body = rows('{:.8f}', '{:.9g}', delim, zip(T, X_UM * scale, Y_UM * scale), decimal)
    m = import_csv(write(tmp_path, 'm.csv', head + body))
    np.testing.assert_allclose(m.x, X_UM * 1e-6, rtol=1e-7, atol=1e-15)
    np.testing.assert_allclose(m.y, Y_UM * 1e-6, rtol=1e-7, atol=1e-15)
    assert m.sample_rate == pytest.approx(FS, rel=1e-6)


def test_units_row_time_unit_and_one_channel(tmp_path):
    text = 'Messung;Spindel 2\nZeit;Weg\nms;µm\n' + rows(
        '{:.6f}', '{:.6f}', ';', zip(T * 1e3, X_UM), decimal=',')
    m = import_csv(write(tmp_path, 'one.csv', text))
    assert m.y is None
    np.testing.assert_allclose(m.time, T, atol=1e-12)
    np.testing.assert_allclose(m.x, X_UM * 1e-6, atol=1e-12)


def test_units_and_columns_from_arguments(tmp_path):
    text = 'sample,secs,a,b,c\n' + ''.join(
        f'{i},{t:.8f},{9.0},{x:.6f},{y:.6f}\n' for i, (t, x, y) in enumerate(zip(T, X_UM, Y_UM)))
    p = write(tmp_path, 'args.csv', text)
    m = import_csv(p, time_column='secs', x_column='b', y_column=4, unit='um')
    np.testing.assert_allclose(m.x, X_UM * 1e-6, atol=1e-12)
    np.testing.assert_allclose(m.y, Y_UM * 1e-6, atol=1e-12)
    m = import_csv(p, time_column=1, x_column='c', unit='mm', header_row=1)
    assert m.y is None and m.x[0] == pytest.approx(Y_UM[0] * 1e-3)
    # no header at all: by position, unit required
    bare = write(tmp_path, 'bare.csv', rows('{:.8f}', '{:.6f}', ',', zip(T, X_UM, Y_UM)))
    m = import_csv(bare, unit='um')
    np.testing.assert_allclose(m.y, Y_UM * 1e-6, atol=1e-12)
    with pytest.raises(ValueError, match=r'bare\.csv:1: .*no unit'):
        import_csv(bare)


def test_shift_jis_export(tmp_path):
    text = '"ファイル名","WAVE1.CSV"\n"Time","CH1[mm]"\n' + rows('{:.8f}', '{:.6f}', ',',
                                                              zip(T, X_UM * 1e-3))
    m = import_csv(write(tmp_path, 'sj.csv', text, encoding='cp932'))
    np.testing.assert_allclose(m.x, X_UM * 1e-6, atol=1e-9)
    assert any('cp932' in n for n in m.notes)


def good_text(delim=','):
    return (f'run{delim}7\ntime[s]{delim}x[um]{delim}y[um]\n'
            + rows('{:.8f}', '{:.6f}', delim, zip(T, X_UM, Y_UM)))


def line_of(text, needle):
    return next(i for i, ln in enumerate(text.splitlines(), 1) if needle in ln)


def test_missing_column_names_file_and_header_line(tmp_path):
    p = write(tmp_path, 'g.csv', good_text())
    with pytest.raises(ValueError, match=r'g\.csv:2: no x column .CH9.'):
        import_csv(p, x_column='CH9')
    only_time = write(tmp_path, 't.csv', 'time[s],rpm\n0,1\n1e-5,2\n')
    with pytest.raises(ValueError, match=r't\.csv:1: no displacement column'):
        import_csv(only_time)


def test_nan_names_file_and_line(tmp_path):
    text = good_text().replace(f'{X_UM[10]:.6f}', 'NaN', 1)
    p = write(tmp_path, 'nan.csv', text)
    with pytest.raises(ValueError, match=rf'nan\.csv:{line_of(text, "NaN")}: .*finite'):
        import_csv(p)
    with pytest.warns(MeasuredDataWarning, match='used the 10 rows'):
        m = import_csv(p, on_error='truncate')
    assert m.n == 10 and any('warning' in n for n in m.notes)


def test_non_monotonic_time_names_line(tmp_path):
    lines = good_text().splitlines()
    lines[2 + 20], lines[2 + 21] = lines[2 + 21], lines[2 + 20]
    text = '\n'.join(lines) + '\n'
    p = write(tmp_path, 'mono.csv', text)
    with pytest.raises(ValueError, match=r'mono\.csv:24: time is not increasing'):
        import_csv(p)


def test_unknown_unit_names_line(tmp_path):
    text = good_text().replace('x[um]', 'x[furlong]')
    p = write(tmp_path, 'u.csv', text)
    with pytest.raises(ValueError, match=r'u\.csv:2: .*unknown displacement unit .furlong.'):
        import_csv(p, x_column='x', y_column='y')
    with pytest.raises(ValueError, match=r'u\.csv:2: .*unknown displacement unit .parsec.'):
        import_csv(p, unit='parsec')
    with pytest.warns(MeasuredDataWarning, match='furlong'):  # auto: the y column alone
        assert import_csv(p).y is None
    with pytest.raises(ValueError, match=r'u2\.csv:2: .*unknown time unit'):
        import_csv(write(tmp_path, 'u2.csv', good_text().replace('time[s]', 'time[fortnight]')))
    volts = good_text().replace('[um]', '[V]')
    with pytest.raises(ValueError, match=r'v\.csv:2: .*scale_um_per_v'):
        import_csv(write(tmp_path, 'v.csv', volts))


def test_ragged_rows(tmp_path):
    lines = good_text(';').splitlines()
    lines[12] = lines[12] + ';0.5'
    text = '\n'.join(lines) + '\n'
    with pytest.raises(ValueError, match=r'r\.csv:13: ragged row'):
        import_csv(write(tmp_path, 'r.csv', text))
    # a last line cut off by an interrupted export: the rest is used, with a warning
    cut = good_text().rstrip('\n')
    cut = cut[:cut.rfind(',') - 2]
    with pytest.warns(MeasuredDataWarning, match=r'line 66: .*used the 63 rows'):
        m = import_csv(write(tmp_path, 'cut.csv', cut))
    assert m.n == N - 1


def test_not_csv_data_and_uneven_sampling(tmp_path):
    with pytest.raises(ValueError, match=r'words\.csv: no numeric data rows'):
        import_csv(write(tmp_path, 'words.csv', 'just,words\nand,more\n'))
    t = T.copy()
    t[30:] += 0.3 / FS
    text = 'time[s],x[um]\n' + rows('{:.9f}', '{:.6f}', ',', zip(t, X_UM))
    with pytest.warns(MeasuredDataWarning, match='sampling interval varies'):
        import_csv(write(tmp_path, 'uneven.csv', text))


# --- measured data in MCAP files ----------------------------------------------------------------

def _bag(tmp_path, name, fill, chunk_size=4096):
    p = tmp_path / name
    with BagWriter(p, chunk_size=chunk_size) as w:
        fill(w)
    return p


def test_import_vector3_and_point_stamped(tmp_path):
    def fill(w):
        w.add_topic('/probe/xy', 'geometry_msgs/msg/Vector3Stamped')
        w.add_topic('/probe/p', 'geometry_msgs/msg/PointStamped')
        for i, (x, y) in enumerate(zip(X_UM, Y_UM)):
            ns = 1_000_000_000 + i * 10_000
            h = cdr.Header(cdr.Time.from_ns(ns), 'probe')
            w.write_msg('/probe/xy', cdr.Vector3Stamped(h, cdr.Vector3(x * 1e-6, y * 1e-6, 0)))
            w.write_msg('/probe/p', cdr.PointStamped(h, cdr.Point(x, y, 0)))
    p = _bag(tmp_path, 'vec.mcap', fill)
    m = import_mcap(p, '/probe/xy')
    np.testing.assert_allclose(m.x, X_UM * 1e-6)
    np.testing.assert_allclose(m.y, Y_UM * 1e-6)
    np.testing.assert_allclose(m.time, 1.0 + T, atol=1e-12)
    assert m.sample_rate == pytest.approx(FS, rel=1e-6)
    m = import_mcap(p, '/probe/p', unit='um')
    np.testing.assert_allclose(m.y, Y_UM * 1e-6)
    with pytest.raises(ValueError, match=r'vec\.mcap: several topics .*/probe/xy'):
        import_mcap(p)


def test_import_float64_blocks_and_clouds(tmp_path):
    block = 16

    def fill(w):
        w.add_topic('/measured', 'std_msgs/msg/Float64MultiArray')
        w.add_topic('/spindle/displacement', 'sensor_msgs/msg/PointCloud2')
        for k in range(N // block):
            s = slice(k * block, (k + 1) * block)
            ns = 500_000_000 + int(round(k * block / FS * 1e9))
            inter = np.column_stack([X_UM[s], Y_UM[s]]).reshape(-1)
            w.write_msg('/measured', cdr.Float64MultiArray(cdr.MultiArrayLayout(
                [cdr.MultiArrayDimension('samples', block, 2 * block),
                 cdr.MultiArrayDimension('xy', 2, 2)], 0), inter), log_time_ns=ns)
            w.write_msg('/spindle/displacement', cdr.displacement_cloud(
                ns, X_UM[s] * 1e-6, Y_UM[s] * 1e-6, sample_rate=FS))
    p = _bag(tmp_path, 'blocks.mcap', fill, chunk_size=512)
    m = import_mcap(p, '/measured', unit='µm')
    np.testing.assert_allclose(m.x, X_UM * 1e-6)
    np.testing.assert_allclose(m.y, Y_UM * 1e-6)
    np.testing.assert_allclose(m.time, 0.5 + T, atol=1e-9)
    assert m.sample_rate == pytest.approx(FS, rel=1e-6)
    c = import_mcap(p, '/spindle/displacement')
    np.testing.assert_allclose(c.x, X_UM * 1e-6)
    np.testing.assert_allclose(c.time, 0.5 + T, atol=1e-9)
    # a cut-off recording: the readable part, with a warning
    cut = tmp_path / 'cut.mcap'
    with open(p, 'rb') as f:
        ends = sorted(c.chunk_start_offset + c.chunk_length
                      for c in make_reader(f).get_summary().chunk_indexes)
    assert len(ends) >= 3
    cut.write_bytes(p.read_bytes()[:ends[1] + 1])
    with pytest.warns(MeasuredDataWarning, match='incomplete MCAP') as caught:
        part = import_mcap(cut, '/measured', unit='um', sample_rate=FS)
    assert not [w for w in caught if issubclass(w.category, TruncatedMcapWarning)]  # ours only
    assert 0 < part.n < N and np.allclose(part.x, X_UM[:part.n] * 1e-6)


def test_import_mcap_errors(tmp_path):
    def fill(w):
        w.add_topic('/v', 'geometry_msgs/msg/Vector3Stamped')
        for i, ns in enumerate([3, 2, 5]):  # stamps out of order, log times in order
            w.write_msg('/v', cdr.Vector3Stamped(cdr.Header(cdr.Time.from_ns(ns * 10**6)),
                                                 cdr.Vector3(i, i, 0)), log_time_ns=i + 1)
    p = _bag(tmp_path, 'bad.mcap', fill)
    with pytest.raises(ValueError, match=r'bad\.mcap: topic /v sample 1: time is not'):
        import_mcap(p)
    with pytest.raises(ValueError, match=re.escape(str(p))):
        import_mcap(p, unit='furlong')
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        with pytest.raises(ValueError, match='no messages'):
            import_mcap(p, '/none')


def test_bad_value_in_a_long_file_names_its_line(tmp_path):
    """numpy parses the body; a value it cannot read is then found and named by line."""
    t = np.arange(5000) / FS
    lines = good_text().splitlines()[:2] + [f'{a:.8f},{1e3 * a:.6f},{-a:.6f}' for a in t]
    lines[3000] = lines[3000].replace(lines[3000].split(',')[1], '0.12.5')
    p = write(tmp_path, 'long.csv', '\n'.join(lines) + '\n')
    with pytest.raises(ValueError, match=r"long\.csv:3001: column 'x': '0\.12\.5' is not a "
                                         'number'):
        import_csv(p)
    with pytest.warns(MeasuredDataWarning, match=r'line 3001: .*used the 2998 rows'):
        assert import_csv(p, on_error='truncate').n == 2998


@pytest.mark.parametrize('how', ['crlf', 'cr', 'blank', 'long_header', 'no_final_newline'])
def test_line_ends_blank_lines_and_long_headers(tmp_path, how):
    """numpy reads the body from the file after the header lines; what would make its rows and
    our line numbers differ (line ends, a blank line, a header longer than the lines looked at
    first) is handled, and a bad value is still named by its line."""
    head = ['run,7' + ' ' * 1000] * (300 if how == 'long_header' else 1) + ['time[s],x[um],y[um]']
    lines = head + rows('{:.8f}', '{:.6f}', ',', zip(T, X_UM, Y_UM)).splitlines()
    if how == 'blank':
        lines.insert(len(head) + 10, '')
    end = {'crlf': '\r\n', 'cr': '\r'}.get(how, '\n')
    text = end.join(lines) + ('' if how == 'no_final_newline' else end)
    m = import_csv(write(tmp_path, 'l.csv', text))
    np.testing.assert_allclose(m.x, X_UM * 1e-6, atol=1e-12)
    np.testing.assert_allclose(m.time, T, atol=1e-12)
    assert f'header row at line {len(head)}' in m.notes
    k = len(head) + 20  # a bad value on line k + 1
    lines[k] = lines[k].replace(lines[k].split(',')[1], 'x1')
    bad = end.join(lines) + end
    with pytest.raises(ValueError, match=rf"b\.csv:{k + 1}: column 'x': 'x1' is not a number"):
        import_csv(write(tmp_path, 'b.csv', bad))


@pytest.mark.parametrize('delim, decimal', [(',', '.'), (';', ',')])
def test_blank_lines_and_bad_values_are_named_by_their_line(tmp_path, delim, decimal):
    """A body numpy does not take whole (a blank line, a value that is not a finite number) is
    read line by line: the line named counts the blank lines, with a decimal comma too."""
    head = [f'run{delim}7', delim.join(['time[s]', 'x[um]', 'y[um]'])]
    body = rows('{:.8f}', '{:.6f}', delim, zip(T, X_UM, Y_UM), decimal).splitlines()
    lines = head + body[:5] + ['', '  '] + body[5:]
    m = import_csv(write(tmp_path, 'blank.csv', '\n'.join(lines) + '\n\n'))
    np.testing.assert_allclose(m.x, X_UM * 1e-6, atol=1e-12)
    k = len(head) + 7 + 20  # line k + 1: the 26th row

    def with_x(value):
        f = lines[k].split(delim)
        return '\n'.join(lines[:k] + [delim.join([f[0], value, f[2]])] + lines[k + 1:]) + '\n'
    for value, why in [('inf', 'is not a finite number'), ('x1', 'is not a number')]:
        p = write(tmp_path, 'bad.csv', with_x(value))
        with pytest.raises(ValueError, match=rf"bad\.csv:{k + 1}: column 'x': '{value}' {why}"):
            import_csv(p)
        with pytest.warns(MeasuredDataWarning, match=rf'line {k + 1}: .*used the 25 rows'):
            assert import_csv(p, on_error='truncate').n == 25
    # a value Python's float() reads but numpy does not: the rows numpy refuses, from line 3
    with pytest.raises(ValueError, match=r'under\.csv:3: the rows do not parse'):
        import_csv(write(tmp_path, 'under.csv', with_x('1_0')))
