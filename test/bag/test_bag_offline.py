"""Bags without ROS: writer format, both readers, repair after SIGKILL, checks, bad input."""

from dataclasses import replace
import json
import os
import signal
import subprocess
import sys

import numpy as np
import pytest
from sdbm_ros.bag.from_trace import trace_to_bag
from sdbm_ros.bag.writer import BagWriter, typestore
from sdbm_ros.core.closed_loop import simulate_scenario
from sdbm_ros.core.config import config_path
from sdbm_ros.core.design import load_design_config
from sdbm_ros.core.scenario import load_scenario
import yaml

_, SETUP, _ = load_design_config(config_path('design.yaml'))
META_FIELDS = (
    'version',
    'storage_identifier',
    'duration',
    'starting_time',
    'message_count',
    'topics_with_message_count',
    'relative_file_paths',
    'files',
)


@pytest.fixture(scope='module')
def fig6_bag(tmp_path_factory):
    """Write the core's offline closed loop on fig6, written as a bag of the interface."""
    from sdbm_ros.bag.from_trace import setup_parameters

    sc = load_scenario('fig6')
    tr = simulate_scenario(SETUP, sc)
    return trace_to_bag(
        tr, tmp_path_factory.mktemp('b') / 'fig6', params=setup_parameters(SETUP, sc.creep)
    ), tr


def sdbm(*args):
    return subprocess.run(
        [os.path.join(os.path.dirname(sys.executable), 'sdbm'), *args],
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_metadata_has_every_rosbag2_v9_field(fig6_bag):
    bag, tr = fig6_bag
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    for f in META_FIELDS:
        assert f in info, f
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['message_count'] == 10 * tr.t.size + 2  # + the plant's and controller's parameters
    for t in info['topics_with_message_count']:
        md = t['topic_metadata']
        assert md['serialization_format'] == 'cdr' and md['type_description_hash'].startswith(
            'RIHS01_'
        )
        assert 'offered_qos_profiles' in md
        assert t['message_count'] == (1 if md['name'].endswith('/parameters') else tr.t.size)
        assert md['type_description_hash'] == typestore().hash_rihs01(md['type'])
    assert info['duration']['nanoseconds'] == pytest.approx(tr.t[-1] * 1e9, abs=1e3)


def test_rosbags_anyreader_reads_every_message(fig6_bag):
    from rosbags.highlevel import AnyReader

    bag, tr = fig6_bag
    with AnyReader([bag]) as r:
        conns = [c for c in r.connections if c.topic == '/sdbm1/wheel/creep']
        s = [r.deserialize(d, c.msgtype).vector.x for c, _, d in r.messages(connections=conns)]
    np.testing.assert_allclose(s, tr.s)


def test_the_reader_decodes_every_interface_field_as_rosbags_does(fig6_bag):
    """read_bag unpacks the stamped topics with the nodes' codec: rosbags' values, bit for bit."""
    from rosbags.highlevel import AnyReader
    from sdbm_ros.bag.reader import INTERFACE, read_bag

    bag, tr = fig6_bag
    run = read_bag(bag).runs['/sdbm1']
    n = 0
    with AnyReader([bag]) as r:
        for c in r.connections:
            rel = next((k for k in INTERFACE if c.topic.endswith('/' + k)), None)
            if rel is None or not c.msgtype.endswith('Stamped'):
                continue
            msgs = [r.deserialize(d, c.msgtype) for _, _, d in r.messages(connections=[c])]
            ser = run.series[rel]
            st = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in msgs])
            assert np.array_equal(ser.t, st), rel
            for col, path in INTERFACE[rel][1]:
                want = []
                for m in msgs:
                    x = m
                    for part in path.split('.'):
                        x = getattr(x, part)
                    want.append(x)
                assert np.array_equal(ser.cols[col], np.array(want)), (rel, col)
                n += 1
    assert n >= 8  # every stamped topic of the interface in the bag, each of its columns


def test_mcap_reader_with_ros2_decoder_reads_schemas_and_times(fig6_bag):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    bag, tr = fig6_bag
    with open(bag / 'fig6_0.mcap', 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert reader.get_header().profile == 'ros2'
        for sch in summary.schemas.values():
            assert sch.encoding == 'ros2msg'
            if sch.name.endswith('Stamped'):
                assert (
                    'MSG: std_msgs/Header' in sch.data.decode()
                    and 'MSG: builtin_interfaces/Time' in sch.data.decode()
                )
        assert summary.statistics.message_count == 10 * tr.t.size + 2
        assert all(
            ch.message_encoding == 'cdr' and 'offered_qos_profiles' in ch.metadata
            for ch in summary.channels.values()
        )
        n = 0
        for schema, channel, message, decoded in reader.iter_decoded_messages(
            topics=['/sdbm1/wheel/creep']
        ):
            stamp = decoded.header.stamp.sec * 1_000_000_000 + decoded.header.stamp.nanosec
            assert message.publish_time == stamp  # publish time = the message's stamp
            n += 1
        assert n == tr.t.size


def test_the_adhesion_utilisation_takes_the_demand_where_the_rail_carries_more(tmp_path):
    """
    Where the demand asks less than the rail's peak, the demand is the yardstick (0.15.4).

    The ideal stop holds a wheel at the peak only where the demand exceeds it; against the peak
    alone a wheel in slide protection on rail that carries its demand read low (measured with
    encoder noise: 0.85 of the peak, the stop +2.7 %). fig6's run with the demand of its
    second half of slide protection written as 60 % of what the rail carries there.
    """
    from sdbm_ros.bag.check import check_bag, Criteria
    from sdbm_ros.bag.from_trace import setup_parameters
    from sdbm_ros.bag.reader import read_bag
    from sdbm_ros.core.creep import NAMED_SETS, peak

    sc = load_scenario('fig6')
    tr = simulate_scenario(SETUP, sc)
    sl = (tr.mode == 'slide_protection') & (tr.v > 3 / 3.6)
    idx = np.nonzero(sl)[0]
    gain = SETUP.vehicle.rolling_torque_gain
    f_pk = np.array([peak(float(v), NAMED_SETS['fig6'])[1] for v in tr.v])
    low = idx[idx.size // 2:]
    dem = tr.demand.copy()
    dem[low] = -0.6 * f_pk[low] * gain
    tr2 = replace(tr, demand=dem)
    r = check_bag(read_bag(trace_to_bag(tr2, tmp_path / 'b',
                                        params=setup_parameters(SETUP, sc.creep))),
                  Criteria())['sdbms'][0]['adhesion_utilisation']
    yard = np.minimum(f_pk[sl], -dem[sl] / gain)
    want = np.mean(tr.f_x[sl] / yard)
    against_peak = np.mean(tr.f_x[sl] / f_pk[sl])
    assert want > against_peak + 0.2  # premise: the yardstick matters here
    assert r['mean'] == pytest.approx(want, rel=2e-3), (r, want, against_peak)
    assert 'min(f_x,peak(v), f_x,demand)' in r['definition']


@pytest.mark.long
def test_check_passes_on_the_core_loop_and_plot_export_work(fig6_bag, tmp_path):
    bag, tr = fig6_bag
    r = sdbm('bag', 'check', str(bag), '--json')
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr
    import json

    rep = json.loads(r.stdout)['sdbms'][0]
    assert rep['lockups'] == [] and abs(rep['slide_protection']['mean_error']) < 0.02
    assert abs(rep['skid_protection']['mean_error']) < 0.05
    assert rep['stopping']['time_s'] > 0 and rep['stopping']['distance_m'] > 0
    # the check's own numbers against the trace
    from sdbm_ros.core.creep import NAMED_SETS, peak

    sl = (tr.mode == 'slide_protection') & (tr.v > 3 / 3.6)
    f_pk = np.array([peak(float(v), NAMED_SETS['fig6'])[1] for v in tr.v[sl]])
    # the yardstick: the peak, or what the demand asks where that is less (the ideal stop's)
    f_dem = -tr.demand[sl] / SETUP.vehicle.rolling_torque_gain
    assert rep['adhesion_utilisation']['mean'] == pytest.approx(
        np.mean(tr.f_x[sl] / np.minimum(f_pk, f_dem)), rel=2e-3
    )
    r = sdbm('bag', 'plot', str(bag), '-o', str(tmp_path / 'p.png'))
    assert r.returncode == 0 and (tmp_path / 'p.png').stat().st_size > 20000
    r = sdbm('bag', 'export', str(bag), '--csv', str(tmp_path / 'x.csv'))
    assert r.returncode == 0
    lines = (tmp_path / 'x.csv').read_text().splitlines()
    assert lines[0].startswith('t [s],v [m/s],omega [rad/s]') and len(lines) == tr.t.size + 1
    assert 'e-3' not in (tmp_path / 'x.csv').read_text()  # no denormal noise (4.94e-324)
    r = sdbm('bag', 'info', str(bag))
    assert r.returncode == 0 and '/sdbm1/wheel/creep' in r.stdout
    # one naming scheme: beside the bag, named after it; the suffix added when missing
    r = sdbm('bag', 'plot', str(bag))
    assert r.returncode == 0 and (bag.parent / 'fig6.png').stat().st_size > 20000, r.stderr
    assert not list(bag.glob('*.png'))  # nothing written into the bag
    r = sdbm('bag', 'export', str(bag), '--csv', str(tmp_path / 'no_suffix'))
    assert r.returncode == 0 and (tmp_path / 'no_suffix.csv').exists(), r.stdout


def test_a_wall_time_csv_starts_at_0_as_the_plots_and_keeps_the_stamps(fig6_bag, tmp_path):
    """Issue #20: t [s] was the epoch in wall-time CSVs while the plots start at 0."""
    _, tr = fig6_bag
    wall = trace_to_bag(tr, tmp_path / 'wall', t0_ns=1_797_000_000_000_000_000)
    r = sdbm('bag', 'export', str(wall), '--csv', str(tmp_path / 'wall.csv'))
    assert r.returncode == 0, r.stderr
    lines = (tmp_path / 'wall.csv').read_text().splitlines()
    head = lines[0].split(',')
    assert head[0] == 't [s]' and head[-1] == 'stamp [s]'
    rows = [ln.split(',') for ln in lines[1:]]
    t = np.array([float(x[0]) for x in rows])
    stamp = np.array([float(x[-1]) for x in rows])
    assert t[0] == 0.0 and t[-1] == pytest.approx(tr.t[-1], abs=1e-6)
    np.testing.assert_allclose(stamp - t, 1_797_000_000.0, atol=1e-5)


def test_check_fails_a_run_that_locks_the_wheel(tmp_path):
    """
    Slide protection set to s_R = 0.97.

    The wheel slides at s > 0.9 -> lock-up events, exit 1.
    """
    c = SETUP.controller
    bad = replace(
        SETUP, controller=replace(c, s_ref=0.97, seek_b=replace(c.seek_b, enabled=False))
    )
    tr = simulate_scenario(bad, load_scenario('fig6'))
    bag = trace_to_bag(tr, tmp_path / 'locked')
    r = sdbm('bag', 'check', str(bag))
    assert r.returncode == 1
    assert 'FAIL] lock-up events' in r.stdout


def test_criteria_file_sets_thresholds_and_bad_criteria_are_named(fig6_bag, tmp_path):
    bag, _ = fig6_bag
    c = tmp_path / 'c.yaml'
    c.write_text('max_stopping_distance_m: 1.0\ncreep: fig6\nmin_adhesion_utilisation: 0.5\n')
    r = sdbm('bag', 'check', str(bag), '--criteria', str(c))
    assert (
        r.returncode == 1 and 'FAIL] stopping distance' in r.stdout and 'Polach peak' in r.stdout
    )
    c.write_text('max_lockupz: 1\n')
    r = sdbm('bag', 'check', str(bag), '--criteria', str(c))
    assert r.returncode == 2 and 'max_lockupz' in r.stderr


WRITER_CHILD = r"""
import sys, time
from sdbm_ros.bag.writer import BagWriter, typestore
ts = typestore()
S = ts.types["std_msgs/msg/String"]
w = BagWriter(sys.argv[1], flush_period=3600.0)
w.add_topic("/x", "std_msgs/msg/String")
for i in range(1000):
    w.write("/x", ts.serialize_cdr(S(data=str(i)), "std_msgs/msg/String"), 1_000_000_000 + i *
    1_000_000)
    if i == 699:
        w.flush()
        print("flushed 700", flush=True)
time.sleep(60)
"""


def test_sigkill_then_repair_keeps_everything_flushed(tmp_path):
    bag = tmp_path / 'crashed'
    p = subprocess.Popen(
        [sys.executable, '-c', WRITER_CHILD, str(bag)], stdout=subprocess.PIPE, text=True
    )
    assert p.stdout.readline().strip() == 'flushed 700'
    os.kill(p.pid, signal.SIGKILL)
    p.wait()
    assert not (bag / 'metadata.yaml').exists()
    r = sdbm('bag', 'check', str(bag))
    assert r.returncode == 2 and 'sdbm bag repair' in r.stderr and 'Traceback' not in r.stderr
    r = sdbm('bag', 'repair', str(bag))
    assert r.returncode == 0, r.stderr
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as rd:
        vals = [rd.deserialize(d, c.msgtype).data for c, _, d in rd.messages()]
    assert vals == [
        str(i) for i in range(700)
    ]  # all flushed ones, in order; the 300 unflushed are lost
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['message_count'] == 700


def test_missing_topic_and_wrong_type_are_named(tmp_path):
    ts = typestore()
    S = ts.types['std_msgs/msg/String']
    with BagWriter(tmp_path / 'wrong') as w:
        w.add_topic('/sdbm1/wheel/creep', 'std_msgs/msg/String')
        w.write('/sdbm1/wheel/creep', ts.serialize_cdr(S(data='x'), 'std_msgs/msg/String'), 1_000)
    r = sdbm('bag', 'check', str(tmp_path / 'wrong'))
    assert r.returncode == 2 and '/sdbm1/wheel/creep has type std_msgs/msg/String' in r.stderr
    tr = simulate_scenario(SETUP, load_scenario('fig6'))
    bag = trace_to_bag(tr, tmp_path / 'partial')
    # drop the mode (the String and its stamped twin on controller/reference) by rewriting the
    # bag without them
    from rosbags.highlevel import AnyReader

    gone = ('controller/mode', 'controller/reference')
    with AnyReader([bag]) as rd, BagWriter(tmp_path / 'nomode') as w:
        for c in rd.connections:
            if not c.topic.endswith(gone):
                w.add_topic(c.topic, c.msgtype)
        for c, t, d in rd.messages():
            if not c.topic.endswith(gone):
                w.write(c.topic, d, t)
    r = sdbm('bag', 'check', str(tmp_path / 'nomode'))
    assert r.returncode == 2 and '/sdbm1/controller/mode' in r.stderr
    r = sdbm('bag', 'check', str(tmp_path / 'nothing'))
    assert r.returncode == 2 and 'no such bag directory' in r.stderr


def test_split_by_size_and_compression(tmp_path):
    ts = typestore()
    S = ts.types['std_msgs/msg/String']
    with BagWriter(tmp_path / 'split', split_size=20000, compression='zstd') as w:
        w.add_topic('/x', 'std_msgs/msg/String')
        for i in range(3000):
            w.write(
                '/x',
                ts.serialize_cdr(S(data=f'message {i}'), 'std_msgs/msg/String'),
                1_000 + i * 1000,
            )
    info = yaml.safe_load((tmp_path / 'split' / 'metadata.yaml').read_text())[
        'rosbag2_bagfile_information'
    ]
    assert len(info['relative_file_paths']) > 1 and info['message_count'] == 3000
    from rosbags.highlevel import AnyReader

    with AnyReader([tmp_path / 'split']) as rd:
        assert [rd.deserialize(d, c.msgtype).data for c, _, d in rd.messages()] == [
            f'message {i}' for i in range(3000)
        ]


def _chunked_bag(path, n=11000, per_chunk=500):
    ts = typestore()
    S = ts.types['std_msgs/msg/String']
    with BagWriter(path) as w:
        w.add_topic('/t', 'std_msgs/msg/String')
        for i in range(n):
            w.write(
                '/t',
                ts.serialize_cdr(S(data=f'm{i:05d}'), 'std_msgs/msg/String'),
                1_000_000_000 + i,
            )
            if (i + 1) % per_chunk == 0:
                w.flush()  # ends the chunk
    return path


def test_repair_keeps_every_intact_chunk_and_never_overwrites_the_original(tmp_path):
    """
    Issue #12, finding 8: one damaged chunk of 22 used to cost every chunk after it.

    Issue #21: and now not even that chunk: its records are read one by one. The damage here is
    inside one message's payload, which MCAP cannot detect per message (no per-message CRC): that
    message is kept with its damaged bytes, and the chunk is reported as damaged.
    """
    import hashlib

    bag = _chunked_bag(tmp_path / 'b')
    f = next(bag.glob('*.mcap'))
    data = bytearray(f.read_bytes())
    i = data.find(b'm05250')
    data[i:i + 6] = b'XXXXXX'  # inside chunk 11 of 22: its CRC no longer matches
    f.write_bytes(bytes(data))
    digest = hashlib.sha256(bytes(data)).hexdigest()
    # the reader reads around the damage and says what it found
    r = sdbm('bag', 'info', str(bag), '--json')
    assert (
        r.returncode == 0 and 'read around damage' in r.stderr and '1 damaged chunk' in r.stderr
    ), r.stderr
    assert json.loads(r.stdout)['topics'][0]['count'] == 11000
    for _ in range(2):  # a second repair reads the kept original again and never overwrites it
        r = sdbm('bag', 'repair', str(bag))
        assert r.returncode == 0, r.stderr
        assert '11000 messages' in r.stdout
        assert '1 damaged chunk(s) read record by record' in r.stdout
        assert hashlib.sha256((bag / (f.name + '.damaged')).read_bytes()).hexdigest() == digest
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as rd:
        vals = [rd.deserialize(d, c.msgtype).data for c, _, d in rd.messages()]
    assert vals == [f'm{i:05d}' if i != 5250 else 'XXXXXX' for i in range(11000)]


def test_adhesion_utilisation_is_never_nan_and_references_come_from_the_recorded_parameters(
    tmp_path,
):
    """
    Say "not measurable" (with the reason) without recorded parameters or a rail condition.

    With the nodes' parameters in the bag, the utilisation and the references are the run's own.
    """
    import warnings

    from sdbm_ros.bag.check import check_bag, Criteria
    from sdbm_ros.bag.from_trace import setup_parameters
    from sdbm_ros.bag.reader import read_bag

    sc = load_scenario('fig7')
    c0 = SETUP.controller
    retuned = replace(
        SETUP,
        controller=replace(
            c0,
            s_ref=0.22,
            seek_b=replace(c0.seek_b, enabled=False),
            seek_d=replace(c0.seek_d, enabled=False),
        ),
    )
    # a bag of another implementation of the interface: no controller/reference topic
    tr = replace(simulate_scenario(retuned, sc), s_ref=None, v_s_ref=None)
    bare = trace_to_bag(tr, tmp_path / 'bare')
    with warnings.catch_warnings():
        warnings.simplefilter('error')  # no RuntimeWarning (mean of an empty slice, 0/0)
        r = check_bag(read_bag(bare), Criteria())['sdbms'][0]
    assert (
        r['adhesion_utilisation']['mean'] is None
        and 'rail condition is unknown' in r['adhesion_utilisation']['not_measurable']
    )
    assert r['references']['s_ref']['source'].startswith('default')
    assert any(
        v['criterion'].startswith('slide protection') and not v['passed'] for v in r['verdicts']
    )  # 0.22 vs 0.3
    out = sdbm('bag', 'check', str(bare)).stdout
    assert (
        'adhesion utilisation: not measurable (the rail condition is unknown' in out
        and 'nan' not in out.lower()
    )
    rec = trace_to_bag(tr, tmp_path / 'rec', params=setup_parameters(retuned, sc.creep))
    r = check_bag(read_bag(rec), Criteria())['sdbms'][0]
    assert r['references']['s_ref'] == {
        'values': [0.22],
        'from_s': [0.0],
        'source': 'recorded parameters of /sdbm1/controller',
    }
    # a fixed s_R = 0.22 holds the wheel past the peak: every criterion passes but the adhesion
    # utilisation (the default limit 0.85)
    failed = [v['criterion'] for v in r['verdicts'] if not v['passed']]
    assert failed == ['adhesion utilisation'], failed
    assert 0.2 < r['adhesion_utilisation']['mean'] < 0.85
    assert (
        r['adhesion_utilisation']['rail_condition_from'] == 'recorded parameters of /sdbm1/plant'
    )
    # a limit on a figure that cannot be measured fails, saying why
    c = tmp_path / 'c.yaml'
    c.write_text('min_adhesion_utilisation: 0.5\n')
    res = sdbm('bag', 'check', str(bare), '--criteria', str(c))
    assert res.returncode == 1 and 'FAIL] adhesion utilisation: not measurable' in res.stdout


def test_command_activity_is_reported_and_judged_when_set(fig6_bag, tmp_path):
    """
    Issue #17, point 6: the brake reference's activity in `bag check`.

    The same figures as the offline loop's (one definition); a criteria file's limit judges it.
    """
    from sdbm_ros.core.montecarlo import brake_command_activity

    bag, tr = fig6_bag
    r = sdbm('bag', 'check', str(bag), '--json')
    assert r.returncode == 0, r.stdout[-2000:]
    ca = json.loads(r.stdout)['sdbms'][0]['command_activity']
    want = brake_command_activity(tr.T_B_ref, tr.mode, 0.005)
    assert want is not None and want['samples'] > 1000
    for k in ('step_p99_Nm', 'step_max_Nm', 'total_variation_Nm_per_s', 'at_zero_share'):
        assert abs(ca[k] - want[k]) <= 1e-6 * max(1.0, abs(want[k])), (k, ca[k], want[k])
    assert ca['mode_changes'] == int(np.sum(tr.mode[1:] != tr.mode[:-1]))  # fig6: no checks
    # reported, not judged by default
    assert 'p99 step' not in r.stdout.split('"verdicts"')[1]
    text = sdbm('bag', 'check', str(bag)).stdout
    assert f'step p99 {ca["step_p99_Nm"]:.0f} N m' in text, text
    c = tmp_path / 'c.yaml'
    for limit, rc, word in ((200.0, 0, 'PASS'), (0.5 * ca['step_p99_Nm'], 1, 'FAIL')):
        c.write_text(f'max_brake_ref_step_p99: {limit}\n')
        res = sdbm('bag', 'check', str(bag), '--criteria', str(c))
        assert res.returncode == rc, res.stdout[-2000:]
        assert f'[{word}] brake reference p99 step in slide protection' in res.stdout


def test_the_traction_share_in_skid_protection_is_reported_and_judged_when_set(tmp_path):
    """fig7's drive, adaptive (issue #17: >= 0.9 of the rail's peak) against the paper's -3 m/s."""
    from sdbm_ros.bag.check import Criteria, check_bag
    from sdbm_ros.bag.from_trace import setup_parameters
    from sdbm_ros.bag.reader import read_bag
    from sdbm_ros.core.montecarlo import figures

    sc = load_scenario('fig7')
    shares = {}
    # the paper's fixed creep-velocity reference, past the traction peak of fig7's rail
    paper = replace(SETUP, controller=replace(
        SETUP.controller, v_s_ref=-3.0, seek_d=replace(SETUP.controller.seek_d, enabled=False)))
    for name, setup in (('adaptive', SETUP), ('paper', paper)):
        tr = simulate_scenario(setup, sc)
        bag = trace_to_bag(tr, tmp_path / name, params=setup_parameters(setup, sc.creep))
        r = check_bag(read_bag(bag), Criteria())['sdbms'][0]
        ts = r['traction_share']
        assert ts['rail_condition_from'] == 'recorded parameters of /sdbm1/plant', ts
        # one definition: the Monte Carlo's figure of the same run
        assert abs(ts['mean'] - figures([tr], sc, setup, Criteria())['traction_share']) < 0.01
        assert not any(v['criterion'].startswith('traction') for v in r['verdicts'])
        shares[name] = ts['mean']
    assert 0.9 <= shares['adaptive'] <= 1.0 and shares['paper'] < 0.85, shares
    c = tmp_path / 'c.yaml'
    c.write_text('min_traction_share: 0.9\n')
    res = sdbm('bag', 'check', str(tmp_path / 'paper'), '--criteria', str(c))
    assert res.returncode == 1 and '[FAIL] traction share in skid protection' in res.stdout, (
        res.stdout)
    res = sdbm('bag', 'check', str(tmp_path / 'adaptive'), '--criteria', str(c))
    assert '[PASS] traction share in skid protection' in res.stdout, res.stdout
    assert f'traction share in skid protection {shares["adaptive"]:.3f}' in res.stdout
