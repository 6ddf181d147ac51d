"""
The topic interface of one SDBM, written once (no ROS import).

Every topic of an SDBM's namespace: its type, the fields it uses (with unit),
who publishes it, and whether it is *periodic* (one sample per tick, stamped
with the tick's time) or *state* (published on change; the last value holds).
The nodes, the recorder, the bag reader and checks, the tests and
docs/interface.md read this table.

It also holds the CDR codec of these messages: the nodes publish and take raw
CDR (``Publisher.publish(bytes)``, ``raw=True`` subscriptions), which costs a
few microseconds in ``struct`` where rclpy's Python message objects cost tens
(measured: ``bench/executors.py``).  The bytes are plain ROS 2 CDR (little
endian, encapsulation ``00 01 00 00``), identical to what rclpy serialises,
so any ROS tool reads and writes these topics; big-endian senders are read too.
"""

from __future__ import annotations

from dataclasses import dataclass
import struct

TWIST = 'geometry_msgs/msg/TwistStamped'
VECTOR3 = 'geometry_msgs/msg/Vector3Stamped'
WRENCH = 'geometry_msgs/msg/WrenchStamped'
STRING = 'std_msgs/msg/String'
DIAGNOSTICS = 'diagnostic_msgs/msg/DiagnosticArray'
PARAMETER_EVENT = 'rcl_interfaces/msg/ParameterEvent'

#: number of float64 after the header of each stamped type, and the field path of each
DOUBLES = {
    TWIST: (
        'twist.linear.x',
        'twist.linear.y',
        'twist.linear.z',
        'twist.angular.x',
        'twist.angular.y',
        'twist.angular.z',
    ),
    VECTOR3: ('vector.x', 'vector.y', 'vector.z'),
    WRENCH: (
        'wrench.force.x',
        'wrench.force.y',
        'wrench.force.z',
        'wrench.torque.x',
        'wrench.torque.y',
        'wrench.torque.z',
    ),
}


@dataclass(frozen=True)
class Field:
    """One field of a topic: its column name, message path, unit and meaning."""

    column: str  # name in tables, CSVs and bag readers
    path: str  # field path in the message
    unit: str
    meaning: str


@dataclass(frozen=True)
class Topic:
    """One topic of the interface, relative to the SDBM namespace."""

    name: str  # relative to the SDBM's namespace
    type: str  # noqa: A003 - the ROS type, as ROS names it
    fields: tuple[Field, ...]
    publisher: str  # node name
    periodic: bool  # one sample per tick (True) or on change (False)
    required: bool = True  # a run of the interface must have it
    decoded: bool = True  # fields read into the per-SDBM series (False: read by its own reader)

    @property
    def kind(self) -> str:
        """Return 'periodic' or 'on change'."""
        return 'periodic' if self.periodic else 'on change'


FRAME = 'wheel'

TOPICS: tuple[Topic, ...] = (
    Topic(
        'vehicle/velocity',
        TWIST,
        (Field('v', 'twist.linear.x', 'm/s', 'vehicle speed v'),),
        'plant',
        True,
    ),
    Topic(
        'wheel/velocity',
        TWIST,
        (
            Field('omega', 'twist.angular.y', 'rad/s', 'wheel angular velocity omega'),
            Field('R_omega', 'twist.linear.x', 'm/s', 'wheel circumferential speed R omega'),
        ),
        'plant',
        True,
    ),
    Topic(
        'wheel/creep',
        VECTOR3,
        (
            Field('s', 'vector.x', '-', 'creepage s, eq. (4)'),
            Field('v_s', 'vector.y', 'm/s', 'creep velocity v_s, eq. (3)'),
            Field('f_x', 'vector.z', '-', 'creep force coefficient f_x, eq. (12)'),
        ),
        'plant',
        True,
    ),
    Topic(
        'driver/torque_demand',
        WRENCH,
        (
            Field(
                'demand',
                'wrench.torque.y',
                'N m',
                "driver's demand T_D,des - T_B,des (> 0 drive, < 0 brake)",
            ),
        ),
        'driver',
        True,
    ),
    Topic(
        'drive/torque_ref',
        WRENCH,
        (Field('T_D_ref', 'wrench.torque.y', 'N m', 'drive torque reference, >= 0'),),
        'controller',
        True,
    ),
    Topic(
        'brake/torque_ref',
        WRENCH,
        (Field('T_B_ref', 'wrench.torque.y', 'N m', 'brake torque reference, >= 0'),),
        'controller',
        True,
    ),
    Topic(
        'drive/torque',
        WRENCH,
        (Field('T_D', 'wrench.torque.y', 'N m', 'actual drive torque, eq. (19)'),),
        'drive',
        True,
    ),
    Topic(
        'brake/torque',
        WRENCH,
        (Field('T_B', 'wrench.torque.y', 'N m', 'actual brake torque, eq. (20)'),),
        'brake',
        True,
    ),
    Topic(
        'controller/mode',
        STRING,
        (Field('mode', 'data', '', 'controller mode (docs/interface.md)'),),
        'controller',
        False,
    ),
    Topic(
        'controller/reference',
        VECTOR3,
        (
            Field('s_R', 'vector.x', '-', 'creepage reference s_R the brake loop used (fixed or '
                  'adhesion-seeking, after its rate limit)'),
            Field(
                'v_s_R', 'vector.y', 'm/s', 'creep velocity reference v_s,R the drive loop used'
            ),
            Field(
                'mode_no', 'vector.z', '-',
                "the controller's mode at this sample, stamped: its number in the mode table "
                'from 1 (1 idle, 2 traction, 3 skid_protection, 4 braking, 5 slide_protection, '
                '6 low_speed, 7 release_lockout, 8 speed_check, 9 fault; 0: not recorded, bags '
                'before 0.10)',
            ),
        ),
        'controller',
        True,
        required=False,
    ),
    # a whole vehicle (``sdbm launch --vehicle``): what the WSP measures and what it estimates
    Topic(
        'sensor/wheel_speed',
        TWIST,
        (
            Field(
                'R_omega_meas',
                'twist.linear.x',
                'm/s',
                'wheel speed R omega as the encoder measures it',
            ),
            Field('omega_meas', 'twist.angular.y', 'rad/s', 'wheel angular velocity as measured'),
        ),
        'vehicle',
        True,
        required=False,
    ),
    Topic(
        'estimate/velocity',
        TWIST,
        (Field('v_est', 'twist.linear.x', 'm/s', "the estimator's reference speed"),),
        'estimator',
        True,
        required=False,
    ),
    Topic(
        'estimate/creep',
        VECTOR3,
        (
            Field('s_est', 'vector.x', '-', 'creepage from the estimate, eq. (4)'),
            Field('v_s_est', 'vector.y', 'm/s', 'creep velocity from the estimate, eq. (3)'),
        ),
        'estimator',
        True,
        required=False,
    ),
    Topic(
        'driver/status',
        STRING,
        (
            Field(
                'status', 'data', '',
                'waiting, running, finished or interrupted (stopped before its end)',
            ),
        ),
        'driver',
        False,
        required=False,
    ),
) + tuple(
    # every node's parameters as it uses them: the whole set at start and again after every change
    # (transient local, so a recorder that matches late still gets them); the bag check judges a
    # run
    # against the references the controller really used
    Topic(
        f'{node}/parameters',
        PARAMETER_EVENT,
        (
            Field(
                'parameters',
                'new_parameters',
                '',
                "the node's whole parameter set at start (after a "
                "change: the whole set again in `changed_parameters`); `stamp`: the node's time "
                'from which '
                'they apply',
            ),
        ),
        node,
        False,
        required=False,
        decoded=False,
    )
    for node in ('plant', 'brake', 'drive', 'controller', 'driver')
)
BY_NAME = {t.name: t for t in TOPICS}
#: the periodic topics every run of the interface has (one SDBM's loop)
PERIODIC = tuple(t.name for t in TOPICS if t.periodic and t.required)
#: periodic topics of a whole vehicle's run only (sensors, estimator)
OPTIONAL_PERIODIC = tuple(t.name for t in TOPICS if t.periodic and not t.required)
#: the topic of a node's parameter snapshots, relative to the node (``<ns>/<node>/parameters``)
PARAMETERS = 'parameters'


def topic(name: str) -> Topic:
    """Return the interface entry of a relative topic name."""
    return BY_NAME[name]


# ---------------------------------------------------------------- CDR codec
_HDR = struct.Struct(
    '<4siII'
)  # encapsulation, stamp.sec, stamp.nanosec, frame_id length (with NUL)
_LE = b'\x00\x01\x00\x00'


def _frame_bytes(frame: str) -> bytes:
    b = frame.encode() + b'\x00'
    return b


def _stamped_prefix(frame: str) -> tuple[bytes, int]:
    """Bytes of frame_id (length, text, NUL, padding) and the offset of the first double."""
    fb = _frame_bytes(frame)
    off = 12 + len(fb)  # CDR offsets count from after the 4-byte encapsulation
    pad = (-off) % 8
    return struct.pack('<I', len(fb)) + fb + b'\x00' * pad, off + pad


class StampedCodec:
    """Pack and unpack one stamped type (header + float64 fields) as CDR bytes."""

    def __init__(self, msgtype: str, frame: str = FRAME):
        self.msgtype = msgtype
        self.paths = DOUBLES[msgtype]
        self.n = len(self.paths)
        prefix, _ = _stamped_prefix(frame)
        self._prefix = prefix
        self._body = struct.Struct(f'<{self.n}d')
        self._ts = struct.Struct('<iI')

    def index(self, path: str) -> int:
        """Return the position of field ``path`` among the doubles."""
        return self.paths.index(path)

    def pack(self, stamp_ns: int, values) -> bytes:
        """``values``: all n doubles in field order."""
        sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
        return _LE + self._ts.pack(sec, nsec) + self._prefix + self._body.pack(*values)

    def unpack(self, data: bytes) -> tuple[int, tuple[float, ...]]:
        """(stamp [ns], doubles) of CDR bytes; raises ValueError if they are not this type."""
        sec, nsec, values = self.unpack_header(data)
        return sec * 1_000_000_000 + nsec, values

    def unpack_header(self, data: bytes) -> tuple[int, int, tuple[float, ...]]:
        """(stamp sec, stamp nanosec, doubles) of CDR bytes, as :meth:`unpack`."""
        if len(data) < 16:
            raise ValueError('CDR message too short')
        end = '<' if data[1] == 1 else '>'
        sec, nsec, ln = struct.unpack_from(end + 'iII', data, 4)
        off = 12 + ln
        off += (-off) % 8
        need = 4 + off + 8 * self.n
        if ln > 4096 or len(data) < need:
            raise ValueError(f'CDR message of {len(data)} bytes is not a {self.msgtype}')
        return sec, nsec, struct.unpack_from(f'{end}{self.n}d', data, 4 + off)


def pack_string(text: str) -> bytes:
    """Return the CDR bytes of a std_msgs/String with ``text``."""
    b = text.encode() + b'\x00'
    return _LE + struct.pack('<I', len(b)) + b


def unpack_string(data: bytes, limit: int = 256) -> str:
    """Return the text of std_msgs/String CDR bytes."""
    end = '<' if data[1] == 1 else '>'
    (ln,) = struct.unpack_from(end + 'I', data, 4)
    if ln == 0 or ln > limit or len(data) < 8 + ln:
        raise ValueError('not a short std_msgs/String')
    return data[8:8 + ln - 1].decode('utf-8', errors='replace')


def markdown_table() -> str:
    """Return the topic table of docs/interface.md (a test compares the two)."""
    rows = [
        '| topic | type | field = meaning [unit] | publisher | when |',
        '|---|---|---|---|---|',
    ]
    for t in TOPICS:
        fields = ', '.join(
            f'`{f.path}` = {f.meaning}' + (f' [{f.unit}]' if f.unit else '') for f in t.fields
        )
        rows.append(f'| `{t.name}` | {t.type} | {fields} | {t.publisher} | {t.kind} |')
    return '\n'.join(rows)
