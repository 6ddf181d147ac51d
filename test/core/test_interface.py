"""Tier (a): the one interface table, its CDR codec and docs/interface.md agree."""

from pathlib import Path
import struct

import pytest
from sdbm_ros.core.interface import (
    markdown_table,
    pack_string,
    PERIODIC,
    StampedCodec,
    TOPICS,
    TWIST,
    unpack_string,
    VECTOR3,
    WRENCH,
)

REPO = Path(__file__).resolve().parents[2]


def test_codec_matches_the_cdr_that_rosbags_writes_and_reads():
    from rosbags.typesys import get_typestore, Stores

    ts = get_typestore(Stores.ROS2_KILTED)
    c = StampedCodec(WRENCH)
    data = c.pack(12_345_678_901, (1.0, 2.0, 3.0, 4.0, -4000.5, 6.0))
    m = ts.deserialize_cdr(data, WRENCH)
    assert (m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id) == (
        12,
        345_678_901,
        'wheel',
    )
    assert m.wrench.torque.y == -4000.5 and m.wrench.force.x == 1.0
    assert bytes(ts.serialize_cdr(m, WRENCH)) == data  # byte for byte
    for typ, n in ((TWIST, 6), (VECTOR3, 3)):
        cc = StampedCodec(typ)
        vals = tuple(float(i) + 0.25 for i in range(n))
        assert cc.unpack(
            bytes(ts.serialize_cdr(ts.deserialize_cdr(cc.pack(7, vals), typ), typ))
        ) == (7, vals)


def test_foreign_frame_ids_and_big_endian_are_read():
    from rosbags.typesys import get_typestore, Stores

    ts = get_typestore(Stores.ROS2_KILTED)
    m = ts.deserialize_cdr(
        StampedCodec(VECTOR3, frame='a_much_longer_frame').pack(5, (0.1, 0.2, 0.3)), VECTOR3
    )
    assert m.header.frame_id == 'a_much_longer_frame'
    le = bytes(ts.serialize_cdr(m, VECTOR3))
    be = bytes(ts.serialize_cdr(m, VECTOR3, little_endian=False))
    assert (
        StampedCodec(VECTOR3).unpack(le)
        == StampedCodec(VECTOR3).unpack(be)
        == (5, (0.1, 0.2, 0.3))
    )
    assert unpack_string(pack_string('slide_protection')) == 'slide_protection'


def test_malformed_bytes_are_refused():
    c = StampedCodec(WRENCH)
    with pytest.raises(ValueError):
        c.unpack(b'\x00\x01\x00\x00' + b'\x00' * 8)
    with pytest.raises(ValueError):
        c.unpack(c.pack(1, (0.0,) * 6)[:-8])
    with pytest.raises(ValueError):
        c.unpack(b'\x00\x01\x00\x00' + struct.pack('<iII', 0, 0, 10**9) + b'x' * 64)


def test_docs_interface_md_shows_the_table():
    doc = (REPO / 'docs' / 'interface.md').read_text()
    assert markdown_table() in doc, (
        "regenerate the table: python -c 'from sdbm_ros.core.interface import "
        "markdown_table; print(markdown_table())'"
    )


def test_every_periodic_topic_has_its_publisher_and_fields():
    assert set(PERIODIC) == {t.name for t in TOPICS if t.periodic and t.required}
    assert {t.name for t in TOPICS if not t.periodic and t.decoded} == {
        'controller/mode',
        'driver/status',
    }
    assert all(t.fields for t in TOPICS)
