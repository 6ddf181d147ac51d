"""
Damaged and cut-off bags, deterministically: seeded damage where the file's layout says.

Every test knows which messages were written and where each one lies in the file, so it asserts
that every intact message is kept, that nothing is invented, and what each command says.
"""

from dataclasses import dataclass
from io import BytesIO
import os
from pathlib import Path
import shutil
import struct
import subprocess
import sys

from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import MessageIndex
import numpy as np
import pytest
from sdbm_ros.bag.from_trace import setup_parameters, trace_to_bag
from sdbm_ros.bag.salvage import salvage
from sdbm_ros.bag.writer import BagWriter, CHUNK_DURATION_S, typestore
from sdbm_ros.core.closed_loop import simulate_scenario
from sdbm_ros.core.config import config_path
from sdbm_ros.core.design import load_design_config
from sdbm_ros.core.scenario import load_scenario

_, SETUP, _ = load_design_config(config_path('design.yaml'))
SEED = 20261215


@dataclass
class Layout:
    size: int
    chunks: list  # [(record start, record end, first record byte)]
    messages: dict  # (channel id, log time) -> (data, first byte, end byte) in the file
    summary_start: int


def layout(path: Path) -> Layout:
    """Where every chunk and every message of an intact, uncompressed file lies."""
    buf = path.read_bytes()
    with open(path, 'rb') as fh:
        rd = make_reader(fh)
        summ = rd.get_summary()
        msgs = {(m.channel_id, m.log_time): bytes(m.data) for _, _, m in rd.iter_messages()}
    # the footer: opcode, length 20, summary start, summary offset start, crc; then the magic
    (footer_summary_start,) = struct.unpack_from('<Q', buf, len(buf) - 8 - 29 + 9)
    chunks, where = [], {}
    for ci in summ.chunk_indexes:
        start = ci.chunk_start_offset
        (clen,) = struct.unpack_from('<I', buf, start + 9 + 28)
        first = start + 9 + 32 + clen + 8
        chunks.append((start, start + ci.chunk_length, first))
        for off in ci.message_index_offsets.values():
            (length,) = struct.unpack_from('<Q', buf, off + 1)
            mi = MessageIndex.read(ReadDataStream(BytesIO(buf[off + 9:off + 9 + length])))
            for t, rec in mi.records:
                (rlen,) = struct.unpack_from('<Q', buf, first + rec + 1)
                where[(mi.channel_id, t)] = (first + rec, first + rec + 9 + rlen)
    assert set(where) == set(msgs)
    return Layout(
        len(buf), chunks, {k: (msgs[k], *where[k]) for k in msgs}, footer_summary_start
    )


@pytest.fixture(scope='module')
def fig6(tmp_path_factory):
    sc = load_scenario('fig6')
    tr = simulate_scenario(SETUP, sc)
    bag = trace_to_bag(
        tr, tmp_path_factory.mktemp('d') / 'fig6', params=setup_parameters(SETUP, sc.creep)
    )
    f = bag / 'fig6_0.mcap'
    return bag, f, layout(f)


def sdbm(*args):
    return subprocess.run(
        [os.path.join(os.path.dirname(sys.executable), 'sdbm'), *args],
        capture_output=True,
        text=True,
        timeout=300,
    )


def damage(path: Path, at: int, n: int, seed: int) -> tuple[int, int]:
    data = bytearray(path.read_bytes())
    n = min(n, len(data) - at)
    data[at:at + n] = np.random.default_rng(seed).integers(0, 256, n, dtype=np.uint8).tobytes()
    path.write_bytes(bytes(data))
    return at, at + n


def kept_against_written(sv, lay: Layout, lost_range: tuple[int, int]):
    """Assert every intact message kept, none invented; returns (kept, intact)."""
    kept = {(m.channel_id, m.log_time): bytes(m.data) for m in sv.messages}
    assert len(kept) == len(sv.messages), 'a message was kept twice'
    lo, hi = lost_range
    intact = {k for k, (_, a, b) in lay.messages.items() if b <= lo or a >= hi}
    missing = [k for k in intact if kept.get(k) != lay.messages[k][0]]
    assert not missing, f'{len(missing)} intact messages lost, e.g. {missing[:3]}'
    invented = [k for k in kept if k not in lay.messages]
    assert not invented, f'{len(invented)} messages that were never written, e.g. {invented[:3]}'
    return kept, intact


def test_every_chunk_holds_at_most_a_second_of_the_run(fig6):
    _, _, lay = fig6
    assert len(lay.chunks) >= 19  # a 19.1 s run
    with open(fig6[1], 'rb') as fh:
        for ci in make_reader(fh).get_summary().chunk_indexes:
            assert ci.message_end_time - ci.message_start_time < CHUNK_DURATION_S * 1e9


def test_a_simulated_time_recording_gets_a_chunk_per_second_of_its_stamps(tmp_path):
    """Stamps (sim time) advance 50x faster than the receive time: the stamps bound the chunk."""
    ts = typestore()
    T = ts.types
    with BagWriter(tmp_path / 'sim') as w:
        w.add_topic('/sdbm1/wheel/creep', 'geometry_msgs/msg/Vector3Stamped')
        w.add_topic('/rosout_like', 'std_msgs/msg/String')
        for k in range(2000):  # 10 s of the run at 200 Hz, in 0.2 s of receive time
            stamp = k * 5_000_000
            m = T['geometry_msgs/msg/Vector3Stamped'](
                header=T['std_msgs/msg/Header'](
                    stamp=T['builtin_interfaces/msg/Time'](
                        sec=stamp // 10**9, nanosec=stamp % 10**9
                    ),
                    frame_id='wheel',
                ),
                vector=T['geometry_msgs/msg/Vector3'](x=0.1, y=0.2, z=0.3),
            )
            log = 1_700_000_000_000_000_000 + k * 100_000
            data = ts.serialize_cdr(m, 'geometry_msgs/msg/Vector3Stamped')
            w.write('/sdbm1/wheel/creep', data, log)
            if k % 100 == 0:  # an unstamped topic on the receive clock does not split chunks
                w.write('/rosout_like', ts.serialize_cdr(T['std_msgs/msg/String'](data='x'),
                                                         'std_msgs/msg/String'), log)
    with open(tmp_path / 'sim' / 'sim_0.mcap', 'rb') as fh:
        n = len(make_reader(fh).get_summary().chunk_indexes)
    assert 10 <= n <= 11, n


PLACES = {
    # name -> (where in the file, bytes damaged)
    'first chunk': (lambda lay: (lay.chunks[0][2] + lay.chunks[0][1]) // 2, 3000),
    'middle chunk': (lambda lay: sum(lay.chunks[len(lay.chunks) // 2][1:]) // 2, 3000),
    'last chunk': (lambda lay: sum(lay.chunks[-1][1:]) // 2, 3000),
    'chunk header': (lambda lay: lay.chunks[3][0] + 1, 40),
    'summary': (lambda lay: lay.summary_start + 64, 400),
    'footer': (lambda lay: lay.size - 36, 28),
}


#: the places where the slow readers (plot, export: each a second's rendering or writing) are
#: tried too, one damage in a chunk and one outside: check and info run at every place, and
#: every reader goes through the same salvaging read (sdbm_ros.bag.reader)
EVERY_VERB_AT = ('middle chunk', 'summary')


@pytest.mark.parametrize('place', list(PLACES))
def test_seeded_damage_keeps_every_intact_message(fig6, tmp_path, place):
    src, _, lay = fig6
    bag = tmp_path / 'bag'
    shutil.copytree(src, bag)
    f = bag / 'fig6_0.mcap'
    where, n = PLACES[place]
    rng = damage(f, where(lay), n, SEED + len(place))
    sv = salvage(f)
    kept, intact = kept_against_written(sv, lay, rng)
    in_chunk = place.endswith('chunk')
    if in_chunk:  # only the messages under the damaged bytes are gone, at most a few dozen
        assert len(lay.messages) - len(kept) <= 60
        assert sv.lost_messages() == len(lay.messages) - len(kept)  # counted exactly
    else:
        assert len(kept) == len(lay.messages)
    n_samples = sum(1 for (cid, _) in lay.messages if cid == 1)  # the first topic's samples
    verbs = ('check', 'info', 'plot', 'export') if place in EVERY_VERB_AT else ('check', 'info')
    for verb in verbs:
        extra = {'export': ['--csv', str(tmp_path / 'o')], 'plot': ['-o', str(tmp_path / 'p.png')]}
        r = sdbm('bag', verb, str(bag), *extra.get(verb, []))
        assert 'Traceback' not in r.stderr
        warn = [ln for ln in r.stderr.splitlines() if 'read around damage' in ln]
        # damage in a chunk always shows (its CRC); damage in the summary or the footer only if
        # the reader needs those bytes (rosbags reads the data section without them)
        assert len(warn) == (1 if in_chunk else len(warn) and 1), (verb, r.stderr)
        if warn:
            assert str(bag) in warn[0]
        if in_chunk:
            assert f'{len(lay.messages) - len(kept)} messages lost' in warn[0]
            assert 'lost between t = ' in warn[0]
        if verb == 'check':
            assert r.returncode == (1 if warn else 0), (r.stdout, r.stderr)
            assert ('[FAIL] bag read without damage' in r.stdout) == bool(warn)
            if not in_chunk:  # every sample read
                assert f'{n_samples} samples' in r.stdout, r.stdout
        else:
            assert r.returncode == 0, (verb, r.stdout, r.stderr)
    r = sdbm('bag', 'repair', str(bag))
    assert r.returncode == 0 and 'Traceback' not in r.stderr, r.stderr
    assert f'{len(kept)} messages recovered' in r.stdout
    assert (bag / 'fig6_0.mcap.damaged').exists()  # the original is kept
    r = sdbm('bag', 'info', str(bag))
    assert r.returncode == 0 and 'read around damage' not in r.stderr, r.stderr
    again = salvage(f)
    assert {(m.channel_id, m.log_time) for m in again.messages} == set(kept)
    assert not again.damaged


def test_a_file_cut_anywhere_keeps_every_message_before_the_cut(fig6, tmp_path):
    src, f, lay = fig6
    buf = f.read_bytes()
    c = lay.chunks
    cuts = sorted(
        {int(lay.size * q) for q in np.linspace(0.02, 0.98, 9)}
        | {c[2][0] + 20, c[5][2] + 1000, c[-1][1] + 10, lay.summary_start + 5}
    )
    for cut in cuts:
        g = tmp_path / f'cut_{cut}.mcap'
        g.write_bytes(buf[:cut])
        sv = salvage(g)
        kept, intact = kept_against_written(sv, lay, (cut, lay.size))
        assert not sv.complete
        # what is lost lies after the last intact message: nothing before the cut is missing
        assert len(kept) >= len(intact), cut
    # the command line on one of them: a clear line, repair, then readable
    bag = tmp_path / 'cutbag'
    shutil.copytree(src, bag)
    (bag / 'fig6_0.mcap').write_bytes(buf[: c[len(c) // 2][2] + 5000])
    r = sdbm('bag', 'check', str(bag))
    assert r.returncode == 1 and 'cut off' in r.stderr and 'repair' in r.stderr, r.stderr
    assert 'Traceback' not in r.stderr
    r = sdbm('bag', 'repair', str(bag))
    assert r.returncode == 0, r.stderr
    r = sdbm('bag', 'info', str(bag))
    assert r.returncode == 0 and 'read around damage' not in r.stderr


def test_a_damaged_compressed_chunk_keeps_what_decompresses(tmp_path):
    ts = typestore()
    S = ts.types['std_msgs/msg/String']
    rng = np.random.default_rng(SEED)
    text = [f'message {i:05d} ' + ''.join(rng.choice(list('abcdef'), 600)) for i in range(6000)]
    # chunks of 1 s (1000 messages, about 600 kB): several zstd blocks of 128 kB each
    with BagWriter(tmp_path / 'z', compression='zstd', chunk_size=4_000_000) as w:
        w.add_topic('/x', 'std_msgs/msg/String')
        for i in range(6000):
            w.write('/x', ts.serialize_cdr(S(data=text[i]), 'std_msgs/msg/String'),
                    1_000 + i * 1_000_000)
    f = tmp_path / 'z' / 'z_0.mcap'
    with open(f, 'rb') as fh:
        summ = make_reader(fh).get_summary()
    cis = summ.chunk_indexes
    assert len(cis) >= 5
    victim = cis[len(cis) // 2]
    # damage the second half of the victim's compressed data
    damage(f, victim.chunk_start_offset + victim.chunk_length - 200, 100, SEED)
    sv = salvage(f)
    got = [ts.deserialize_cdr(m.data, 'std_msgs/msg/String').data for m in sv.messages]
    t_in = [(c.message_start_time, c.message_end_time) for c in cis]
    lost = [i for i in range(6000) if text[i] not in set(got)]
    t_lost = [1_000 + i * 1_000_000 for i in lost]
    lo, hi = victim.message_start_time, victim.message_end_time
    assert lost and all(lo <= t <= hi for t in t_lost)  # only the damaged chunk loses
    n_victim = (hi - lo) // 1_000_000 + 1
    assert len(lost) < n_victim / 2  # what decompressed before the damage is kept
    assert sv.lost_messages() == len(lost) and len(t_in) == len(cis)
