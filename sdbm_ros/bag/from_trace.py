"""Write an offline closed-loop run (:class:`sdbm_ros.core.closed_loop.Trace`) as a bag of the interface.

The offline core loop then goes through exactly the same tools as a recorded
graph run (``sdbm bag check|plot|export``): another implementation of the
topic interface, judged from its topics alone.
"""
from __future__ import annotations

from pathlib import Path

from .writer import BagWriter, typestore


def trace_to_bag(trace, directory, *, ns: str = "/sdbm1", t0_ns: int = 1_000_000_000_000, R: float = 0.46) -> Path:
    ts = typestore()
    Time = ts.types["builtin_interfaces/msg/Time"]
    Header = ts.types["std_msgs/msg/Header"]
    Vector3 = ts.types["geometry_msgs/msg/Vector3"]
    Twist = ts.types["geometry_msgs/msg/Twist"]
    TwistStamped = ts.types["geometry_msgs/msg/TwistStamped"]
    Vector3Stamped = ts.types["geometry_msgs/msg/Vector3Stamped"]
    Wrench = ts.types["geometry_msgs/msg/Wrench"]
    WrenchStamped = ts.types["geometry_msgs/msg/WrenchStamped"]
    String = ts.types["std_msgs/msg/String"]
    z = lambda: Vector3(x=0.0, y=0.0, z=0.0)  # noqa: E731
    topics = {
        "vehicle/velocity": "geometry_msgs/msg/TwistStamped", "wheel/velocity": "geometry_msgs/msg/TwistStamped",
        "wheel/creep": "geometry_msgs/msg/Vector3Stamped", "driver/torque_demand": "geometry_msgs/msg/WrenchStamped",
        "drive/torque_ref": "geometry_msgs/msg/WrenchStamped", "brake/torque_ref": "geometry_msgs/msg/WrenchStamped",
        "drive/torque": "geometry_msgs/msg/WrenchStamped", "brake/torque": "geometry_msgs/msg/WrenchStamped",
        "controller/mode": "std_msgs/msg/String"}
    with BagWriter(Path(directory)) as w:
        for rel, ty in topics.items():
            w.add_topic(f"{ns}/{rel}", ty)
        for i in range(trace.t.size):
            ns_t = t0_ns + int(round(trace.t[i] * 1e9))
            hdr = Header(stamp=Time(sec=ns_t // 1_000_000_000, nanosec=ns_t % 1_000_000_000), frame_id="wheel")

            def twist(lx, ay):
                return TwistStamped(header=hdr, twist=Twist(linear=Vector3(x=float(lx), y=0.0, z=0.0),
                                                            angular=Vector3(x=0.0, y=float(ay), z=0.0)))

            def wrench(ty_):
                return WrenchStamped(header=hdr, wrench=Wrench(force=z(), torque=Vector3(x=0.0, y=float(ty_), z=0.0)))

            msgs = {
                "vehicle/velocity": twist(trace.v[i], 0.0),
                "wheel/velocity": twist(R * trace.omega[i], trace.omega[i]),
                "wheel/creep": Vector3Stamped(header=hdr, vector=Vector3(x=float(trace.s[i]), y=float(trace.v_s[i]),
                                                                         z=float(trace.f_x[i]))),
                "driver/torque_demand": wrench(trace.demand[i]), "drive/torque_ref": wrench(trace.T_D_ref[i]),
                "brake/torque_ref": wrench(trace.T_B_ref[i]), "drive/torque": wrench(trace.T_D[i]),
                "brake/torque": wrench(trace.T_B[i]), "controller/mode": String(data=str(trace.mode[i])),
            }
            for rel, m in msgs.items():
                w.write(f"{ns}/{rel}", ts.serialize_cdr(m, topics[rel]), ns_t)
    return Path(directory)
