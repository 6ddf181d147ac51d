"""
Write an offline closed-loop run as a bag of the interface.

The run is a :class:`sdbm_ros.core.closed_loop.Trace`.

The offline core loop then goes through exactly the same tools as a recorded
graph run (``sdbm bag check|plot|export``): another implementation of the
topic interface, judged from its topics alone.
"""

from __future__ import annotations

from pathlib import Path

from .writer import BagWriter, typestore
from ..core.controller import MODES
from ..core.interface import PARAMETER_EVENT, PARAMETERS, TOPICS


def setup_parameters(
    setup, creep, track=None, position_offset: float = 0.0, scenario: str | None = None
) -> dict[str, dict]:
    """
    Return the node parameters of an offline run that the checks read, flat.

    The references and the rail condition (with a track: its file and the wheel's offset), and
    the scenario's name as the driver's ``scenario`` (the plots' titles read it).
    """
    c = setup.controller
    plant: dict = {f'creep.{k}': float(v) for k, v in creep.as_dict().items()}
    if track is not None:
        plant.update(track=track.source, position_offset=float(position_offset))
    out = {
        'plant': plant,
        'controller': {
            's_ref': float(c.s_ref),
            'v_s_ref': float(c.v_s_ref),
            'v_cutoff': float(c.v_cutoff),
        },
    }
    if scenario:
        out['driver'] = {'scenario': str(scenario)}
    return out


def trace_to_bag(
    trace,
    directory,
    *,
    ns: str = '/sdbm1',
    t0_ns: int = 0,
    R: float = 0.46,
    params: dict[str, dict] | None = None,
) -> Path:
    """
    ``trace`` as a bag of the interface.

    ``params`` ({node: {name: value}}) as the nodes' ``<node>/parameters`` snapshots at the start,
    as the nodes publish them.
    """
    ts = typestore()
    Time = ts.types['builtin_interfaces/msg/Time']
    Header = ts.types['std_msgs/msg/Header']
    Vector3 = ts.types['geometry_msgs/msg/Vector3']
    Twist = ts.types['geometry_msgs/msg/Twist']
    TwistStamped = ts.types['geometry_msgs/msg/TwistStamped']
    Vector3Stamped = ts.types['geometry_msgs/msg/Vector3Stamped']
    Wrench = ts.types['geometry_msgs/msg/Wrench']
    WrenchStamped = ts.types['geometry_msgs/msg/WrenchStamped']
    String = ts.types['std_msgs/msg/String']
    z = lambda: Vector3(x=0.0, y=0.0, z=0.0)  # noqa: E731
    # the interface's decoded topics that an offline run has (the driver's status is the graph's;
    # a vehicle's sensor and estimator topics only when the trace has them)
    optional = {
        'sensor/wheel_speed': trace.R_omega_meas is not None,
        'estimate/velocity': trace.v_est is not None,
        'estimate/creep': False,
        'controller/reference': trace.s_ref is not None,
    }
    topics = {
        t.name: t.type
        for t in TOPICS
        if t.decoded and t.name != 'driver/status' and optional.get(t.name, True)
    }
    with BagWriter(Path(directory)) as w:
        for rel, ty in topics.items():
            w.add_topic(f'{ns}/{rel}', ty)
        for node, vals in (params or {}).items():
            topic = f'{ns}/{node}/{PARAMETERS}'
            w.add_topic(topic, PARAMETER_EVENT)
            w.write(
                topic,
                ts.serialize_cdr(
                    _parameter_event(ts, f'{ns}/{node}', vals, t0_ns), PARAMETER_EVENT
                ),
                t0_ns,
            )
        for i in range(trace.t.size):
            ns_t = t0_ns + int(round(trace.t[i] * 1e9))
            hdr = Header(
                stamp=Time(sec=ns_t // 1_000_000_000, nanosec=ns_t % 1_000_000_000),
                frame_id='wheel',
            )

            def twist(lx, ay):
                return TwistStamped(
                    header=hdr,
                    twist=Twist(
                        linear=Vector3(x=float(lx), y=0.0, z=0.0),
                        angular=Vector3(x=0.0, y=float(ay), z=0.0),
                    ),
                )

            def wrench(ty_):
                return WrenchStamped(
                    header=hdr,
                    wrench=Wrench(force=z(), torque=Vector3(x=0.0, y=float(ty_), z=0.0)),
                )

            msgs = {
                'vehicle/velocity': twist(trace.v[i], 0.0),
                'wheel/velocity': twist(R * trace.omega[i], trace.omega[i]),
                'wheel/creep': Vector3Stamped(
                    header=hdr,
                    vector=Vector3(
                        x=float(trace.s[i]), y=float(trace.v_s[i]), z=float(trace.f_x[i])
                    ),
                ),
                'driver/torque_demand': wrench(trace.demand[i]),
                'drive/torque_ref': wrench(trace.T_D_ref[i]),
                'brake/torque_ref': wrench(trace.T_B_ref[i]),
                'drive/torque': wrench(trace.T_D[i]),
                'brake/torque': wrench(trace.T_B[i]),
                'controller/mode': String(data=str(trace.mode[i])),
            }
            if trace.R_omega_meas is not None:
                meas = float(trace.R_omega_meas[i])
                msgs['sensor/wheel_speed'] = twist(meas, meas / R)
            if trace.v_est is not None:
                msgs['estimate/velocity'] = twist(trace.v_est[i], 0.0)
            if trace.s_ref is not None:
                msgs['controller/reference'] = Vector3Stamped(
                    header=hdr,
                    vector=Vector3(
                        x=float(trace.s_ref[i]), y=float(trace.v_s_ref[i]),
                        z=float(MODES.index(str(trace.mode[i])) + 1),  # the mode's number
                    ),
                )
            for rel, m in msgs.items():
                w.write(f'{ns}/{rel}', ts.serialize_cdr(m, topics[rel]), ns_t)
    return Path(directory)


def _parameter_event(ts, node: str, vals: dict, t_ns: int):
    """
    Return a rcl_interfaces/msg/ParameterEvent with ``vals`` as new parameters.

    (floats, ints, bools, strings).
    """
    T = ts.types
    P, PV = T['rcl_interfaces/msg/Parameter'], T['rcl_interfaces/msg/ParameterValue']
    import numpy as np

    def value(x):
        kw = {
            'type': 0,
            'bool_value': False,
            'integer_value': 0,
            'double_value': 0.0,
            'string_value': '',
            'byte_array_value': np.zeros(0, np.uint8),
            'bool_array_value': np.zeros(0, bool),
            'integer_array_value': np.zeros(0, np.int64),
            'double_array_value': np.zeros(0, np.float64),
            'string_array_value': [],
        }
        if isinstance(x, bool):
            kw.update(type=1, bool_value=x)
        elif isinstance(x, int):
            kw.update(type=2, integer_value=x)
        elif isinstance(x, float):
            kw.update(type=3, double_value=x)
        else:
            kw.update(type=4, string_value=str(x))
        return PV(**kw)

    stamp = T['builtin_interfaces/msg/Time'](
        sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000
    )
    return T[PARAMETER_EVENT](
        stamp=stamp,
        node=node,
        new_parameters=[P(name=k, value=value(v)) for k, v in vals.items()],
        changed_parameters=[],
        deleted_parameters=[],
    )
