"""Tier (b): nodes in this process, with parameter overrides and the shipped YAML."""

import time

import pytest
import rclpy
from rclpy.parameter import Parameter
from sdbm_ros.core.config import config_path
from sdbm_ros.core.errors import ConfigError
from sdbm_ros.core.param_specs import NODE_PARAMS


@pytest.fixture
def ctx(request, domain_id):
    args = getattr(request, 'param', [])
    c = rclpy.Context()
    rclpy.init(context=c, args=['--ros-args', *args], domain_id=domain_id)
    yield c
    c.try_shutdown()


def test_every_parameter_is_declared_with_description_unit_and_range(ctx):
    from sdbm_ros.nodes.controller import ControllerNode

    node = ControllerNode(context=ctx)
    try:
        for spec in NODE_PARAMS['controller']:
            d = node.describe_parameter(spec.name)
            assert d.description and spec.description in d.description
            if spec.type is float and spec.lo is not None:
                assert d.floating_point_range[0].from_value == spec.lo
                assert d.floating_point_range[0].to_value == spec.hi
        assert node.describe_parameter('rate_hz').read_only
    finally:
        node.destroy_node()


def test_out_of_range_and_inconsistent_sets_are_refused_with_a_reason(ctx):
    from sdbm_ros.nodes.controller import ControllerNode

    node = ControllerNode(context=ctx)
    try:
        before = node.cfg
        r = node.set_parameters([Parameter('s_ref', value=1.5)])[0]
        assert not r.successful and 's_ref' in r.reason
        r = node.set_parameters([Parameter('wsp.T', value=0.2)])[0]  # T_V = 0.13
        assert not r.successful and 'T_V > T' in r.reason
        assert node.cfg is before  # nothing half-applied
        # an atomic change of two parameters that are only consistent together
        r = node.set_parameters_atomically(
            [Parameter('wsp.T_V', value=0.4), Parameter('wsp.T', value=0.2)]
        )
        assert r.successful
        assert node.cfg[0].wsp.T_V == 0.4 and node.cfg[0].wsp.T == 0.2
    finally:
        node.destroy_node()


@pytest.mark.parametrize('ctx', [['--params-file', str(config_path('sdbm.yaml'))]], indirect=True)
def test_shipped_yaml_is_what_the_nodes_run_with(ctx):
    from sdbm_ros.nodes.actuator import BrakeNode
    from sdbm_ros.nodes.controller import ControllerNode
    from sdbm_ros.nodes.plant import PlantNode

    nodes = [ControllerNode(context=ctx), BrakeNode(context=ctx), PlantNode(context=ctx)]
    try:
        c, b, p = nodes
        assert c.cfg[0].wsp.K_R == 62000.0 and c.cfg[0].wsp.schedule == 'speed'
        assert b.cfg.lag.tau == 0.07 and b.cfg.failsafe == 'demand'
        assert p.cfg.vehicle.lam == 1.1 and p.cfg.vehicle.n == 4
    finally:
        for n in nodes:
            n.destroy_node()


@pytest.mark.parametrize('ctx', [['-p', 'wsp.T:=0.5']], indirect=True)
def test_inconsistent_start_up_parameters_name_the_node_and_rule(ctx):
    from sdbm_ros.nodes.controller import ControllerNode

    with pytest.raises(ConfigError, match=r'controller.*T_V > T'):
        ControllerNode(context=ctx)


@pytest.mark.parametrize('ctx', [['-r', '__ns:=/sdbm7']], indirect=True)
def test_topics_are_relative_to_the_namespace(ctx):
    from sdbm_ros.nodes.plant import PlantNode

    node = PlantNode(context=ctx)
    try:
        names = {n for n, _ in node.get_publisher_names_and_types_by_node('plant', '/sdbm7')}
        assert {'/sdbm7/vehicle/velocity', '/sdbm7/wheel/velocity', '/sdbm7/wheel/creep'} <= names
    finally:
        node.destroy_node()


def _scenario_overrides_file(tmp_path_factory, sim_time):
    from sdbm_ros.core.scenario import load_scenario, node_overrides, ros_params_sections
    import yaml

    sc = load_scenario('fig7')
    f = tmp_path_factory.mktemp('over') / 'over.yaml'
    f.write_text(
        yaml.safe_dump(ros_params_sections(node_overrides(sc, sc.source, sim_time=sim_time)))
    )
    return f


@pytest.fixture
def composed_ctx(tmp_path_factory, domain_id):
    """
    One process with the shipped file and a scenario's overrides.

    As `sdbm launch --composed` and launch/sdbm.launch.py (composed:=true) give them.
    """
    c = rclpy.Context()
    rclpy.init(
        context=c,
        domain_id=domain_id,
        args=[
            '--ros-args',
            '--params-file',
            str(config_path('sdbm.yaml')),
            '--params-file',
            str(_scenario_overrides_file(tmp_path_factory, True)),
        ],
    )
    yield c
    c.try_shutdown()


def test_composed_in_simulated_time_the_plant_is_the_clock_and_the_others_follow_it(composed_ctx):
    from sdbm_ros.nodes.controller import ControllerNode
    from sdbm_ros.nodes.driver import DriverNode
    from sdbm_ros.nodes.plant import PlantNode

    nodes = [
        PlantNode(context=composed_ctx),
        ControllerNode(context=composed_ctx),
        DriverNode(context=composed_ctx),
    ]
    try:
        p, c, d = nodes
        assert p.master and p.pub_clock is not None and p.lockstep
        assert not p.get_parameter(
            'use_sim_time'
        ).value  # its timer must not wait on the clock it publishes
        assert c.lockstep and d.lockstep
        assert (
            p.cfg.creep.mu0 == 0.15 and d.scenario.name == 'fig7'
        )  # each node read its own section
    finally:
        for n in nodes:
            n.destroy_node()


@pytest.mark.parametrize(
    'ctx', [['-p', 'use_sim_time:=true', '-r', '__ns:=/sdbm1']], indirect=True
)
@pytest.mark.walltime
def test_with_an_external_clock_the_nodes_tick_on_it(ctx):
    """
    use_sim_time without the lockstep: the nodes follow a /clock from outside (issue #20).

    A clock publisher in the test plays ``ros2 bag play --clock`` from t = 1000 s, at about
    twice real time; the plant ticks on it, the controller and the actuators answer on its
    stamps, and the driver's fig6 traction drives the wheel.
    """
    import time

    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock
    from sdbm_ros.nodes.actuator import BrakeNode, DriveNode
    from sdbm_ros.nodes.controller import ControllerNode
    from sdbm_ros.nodes.driver import DriverNode
    from sdbm_ros.nodes.plant import PlantNode

    clock = rclpy.create_node('clock_source', context=ctx, namespace='/')
    pub = clock.create_publisher(Clock, '/clock', 10)
    nodes = [PlantNode(context=ctx), BrakeNode(context=ctx), DriveNode(context=ctx),
             ControllerNode(context=ctx), DriverNode(context=ctx)]
    assert all(n.external_clock for n in nodes)
    got = {'wheel/creep': [], 'drive/torque_ref': [], 'drive/torque': []}
    from geometry_msgs.msg import Vector3Stamped, WrenchStamped
    from sdbm_ros.nodes.base import GRAPH_QOS

    for topic in got:
        cls = Vector3Stamped if topic == 'wheel/creep' else WrenchStamped
        clock.create_subscription(
            cls, f'/sdbm1/{topic}',
            lambda m, topic=topic: got[topic].append(
                (m.header.stamp.sec + m.header.stamp.nanosec * 1e-9,
                 getattr(getattr(m, 'wrench', None), 'torque', None))
            ), GRAPH_QOS,
        )
    ex = SingleThreadedExecutor(context=ctx)
    for n in [clock, *nodes]:
        ex.add_node(n)
    try:
        t_sim, t_end = 1000.0, time.monotonic() + 20.0
        while t_sim < 1003.0 and time.monotonic() < t_end:
            t_sim += 0.001
            m = Clock()
            m.clock.sec, m.clock.nanosec = int(t_sim), int(round((t_sim % 1) * 1e9)) % 10**9
            pub.publish(m)
            for _ in range(3):
                ex.spin_once(timeout_sec=0.0)
            time.sleep(0.0005)  # about twice real time on this machine
        for topic, rows in got.items():
            stamps = [t for t, _ in rows]
            assert len(stamps) > 100, (topic, len(stamps))
            # on the external clock (the wall clock reads 1.8e9 s)
            assert 1000.0 <= min(stamps) and max(stamps) <= t_sim + 0.01, topic
        # the controller answers the plant's samples on their stamps, the drive follows it
        creep = {round(t, 3) for t, _ in got['wheel/creep']}
        refs = [t for t, _ in got['drive/torque_ref']]
        assert sum(round(t, 3) in creep for t in refs) > 0.9 * len(refs)
        assert max(tq.y for _, tq in got['drive/torque']) > 1000.0  # fig6 starts in traction
    finally:
        ex.shutdown()
        for n in [clock, *nodes]:
            n.destroy_node()


def test_every_node_publishes_its_parameters_at_start_and_after_a_change(ctx):
    """
    <node>/parameters: the whole set, latched.

    (a late recorder gets it), again after a change.
    """
    from rcl_interfaces.msg import ParameterEvent
    from rclpy.executors import SingleThreadedExecutor
    from sdbm_ros.nodes.base import STATE_QOS
    from sdbm_ros.nodes.controller import ControllerNode

    c = ControllerNode(context=ctx)
    probe = rclpy.create_node('probe', context=ctx)
    got = []
    probe.create_subscription(ParameterEvent, '/controller/parameters', got.append, STATE_QOS)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(c)
    ex.add_node(probe)
    try:

        def spin_until(n):
            import time

            t_end = time.monotonic() + 10
            while len(got) < n and time.monotonic() < t_end:
                ex.spin_once(timeout_sec=0.05)
            assert len(got) >= n, f'{len(got)} parameter snapshots'

        spin_until(1)  # published before the probe existed: transient local
        first = {p.name: p.value.double_value for p in got[0].new_parameters}
        assert (
            first['s_ref'] == 0.3 and first['wsp.K_R'] == 62000.0 and got[0].node == '/controller'
        )
        assert len(got[0].new_parameters) == len(NODE_PARAMS['controller'])
        assert c.set_parameters([Parameter('s_ref', value=0.25)])[0].successful
        spin_until(2)
        snap = {p.name: p.value.double_value for p in got[1].changed_parameters}
        assert snap['s_ref'] == 0.25 and snap['wsp.K_R'] == 62000.0  # the whole set again
    finally:
        ex.shutdown()
        probe.destroy_node()
        c.destroy_node()


@pytest.mark.parametrize('ctx', [['-p', 'scenario:=fig7']], indirect=True)
def test_a_driver_whose_scenario_is_not_the_plants_rail_condition_says_so(ctx):
    """
    A plant on its default rails (fig6's) and a driver started by hand with fig7.

    A WARN fault, named.
    """
    from rclpy.executors import SingleThreadedExecutor
    from sdbm_ros.nodes.driver import DriverNode
    from sdbm_ros.nodes.plant import PlantNode

    p, d = PlantNode(context=ctx), DriverNode(context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(p)
    ex.add_node(d)
    try:
        import time

        t_end = time.monotonic() + 10
        while 'rail_condition' not in d.faults and time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.05)
        msg = d.faults.get('rail_condition', '')
        assert "scenario 'fig7'" in msg and 'mu0 0.1 (scenario 0.15)' in msg, d.faults
        # the plant retuned to the scenario's rails: the fault clears
        assert all(
            r.successful
            for r in p.set_parameters(
                [
                    Parameter(f'creep.{k}', value=float(v))
                    for k, v in d.scenario.creep.as_dict().items()
                ]
            )
        )
        t_end = time.monotonic() + 10
        while 'rail_condition' in d.faults and time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.05)
        assert 'rail_condition' not in d.faults
    finally:
        ex.shutdown()
        d.destroy_node()
        p.destroy_node()


@pytest.mark.parametrize(
    'ctx', [['-p', 'lockstep:=true', '-p', 'use_sim_time:=true', '-r', '__ns:=/sdbm1']],
    indirect=True,
)
def test_lockstep_resends_the_samples_a_late_reader_still_waits_for(ctx):
    """
    A reader that matched after t_0 was sent gets it (the controller waits for t_(k-2)).

    The brake answers two references (t_0, t_1); a volatile subscriber made afterwards hears,
    from the lockstep's re-send, both stamps, not only the last (seen in CI: a vehicle's second
    controller waited for ever for the torques of t = 0).
    """
    import time

    from geometry_msgs.msg import WrenchStamped
    from rclpy.executors import SingleThreadedExecutor
    from sdbm_ros.nodes.actuator import BrakeNode
    from sdbm_ros.nodes.base import GRAPH_QOS

    brake = BrakeNode(context=ctx)
    aux = rclpy.create_node('late_reader', context=ctx, namespace='/sdbm1')
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(brake)
    ex.add_node(aux)
    try:
        assert brake.lockstep
        pub = aux.create_publisher(WrenchStamped, 'brake/torque_ref', GRAPH_QOS)
        deadline = time.monotonic() + 10.0
        while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        for k in (0, 1):
            m = WrenchStamped()
            m.header.stamp.nanosec = k * brake.period_ns
            m.wrench.torque.y = 1000.0
            pub.publish(m)
        while brake.last_t != brake.period_ns and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        assert brake.last_t == brake.period_ns  # both answered, before anyone listened
        got = []
        aux.create_subscription(
            WrenchStamped, 'brake/torque',
            lambda m: got.append(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec), GRAPH_QOS,
        )
        while {0, brake.period_ns} - set(got) and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        assert {0, brake.period_ns} <= set(got), got
    finally:
        ex.shutdown()
        aux.destroy_node()
        brake.destroy_node()


@pytest.mark.parametrize('ctx', [['-r', '__ns:=/sdbm1']], indirect=True)
def test_a_rejected_demand_before_any_good_one_does_not_stop_the_controller(ctx):
    """
    Measurements, then a rejected demand, then silence: the watchdog runs the loop in fault.

    0.9.0: with no good demand yet the demand's age was None, and the watchdog's tick raised
    (seen under load, when a driver's first sample came late and out of order).
    """
    import time

    from geometry_msgs.msg import TwistStamped, Vector3Stamped, WrenchStamped
    from rclpy.executors import SingleThreadedExecutor
    from sdbm_ros.nodes import base
    from sdbm_ros.nodes.base import GRAPH_QOS
    from sdbm_ros.nodes.controller import ControllerNode

    c = ControllerNode(context=ctx)
    aux = rclpy.create_node('sender', context=ctx, namespace='/sdbm1')
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(c)
    ex.add_node(aux)
    failed = len(base.FAILED)
    try:
        pv = aux.create_publisher(TwistStamped, 'vehicle/velocity', GRAPH_QOS)
        pc = aux.create_publisher(Vector3Stamped, 'wheel/creep', GRAPH_QOS)
        pd = aux.create_publisher(WrenchStamped, 'driver/torque_demand', GRAPH_QOS)
        deadline = time.monotonic() + 10.0
        while min(p.get_subscription_count() for p in (pv, pc, pd)) < 1 and (
            time.monotonic() < deadline
        ):
            ex.spin_once(timeout_sec=0.05)
        while not c.measured and time.monotonic() < deadline:
            now = c.get_clock().now().to_msg()
            v, cr = TwistStamped(), Vector3Stamped()
            v.header.stamp = cr.header.stamp = now
            v.twist.linear.x = 10.0
            pv.publish(v)
            pc.publish(cr)
            ex.spin_once(timeout_sec=0.005)
        assert c.measured
        d = WrenchStamped()
        d.header.stamp = c.get_clock().now().to_msg()
        d.wrench.torque.y = float('nan')  # rejected
        pd.publish(d)
        dslot = c.slots['demand']
        while not dslot.n_rejected and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.01)
        assert dslot.n_rejected == 1 and dslot.latest is None  # the premise
        t_end = time.monotonic() + 0.5  # silence: the watchdog's ticks
        while time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.01)
        assert 'measurements' in c.faults
        assert len(base.FAILED) == failed and ctx.ok(), base.FAILED[failed:]
    finally:
        ex.shutdown()
        aux.destroy_node()
        c.destroy_node()


def _stall_once_with_measurements_flowing(ctx, silence=False):
    """
    Feed a controller valid measurements at 200 Hz from a thread; stall its process 0.2 s once.

    Returns (measurement faults raised, the watchdog_stalls the controller reported on
    /diagnostics).  The stall is a callback of this executor that sleeps (a busy or stolen CPU
    does the same to a node's process); the measurements keep coming meanwhile, so they wait in
    the controller's reader and the watchdog's first look after the stall comes before they are
    taken.  ``silence``: the measurements stop for good when the stall begins.
    """
    import threading
    import time

    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import TwistStamped, Vector3Stamped
    from rclpy.executors import SingleThreadedExecutor
    from sdbm_ros.nodes.base import DIAG_QOS, GRAPH_QOS
    from sdbm_ros.nodes.controller import ControllerNode

    c = ControllerNode(context=ctx)
    assert c.STALL_NS < 200_000_000  # the stall below is one
    aux = rclpy.create_node('staller', context=ctx, namespace='/sdbm1')
    sender = rclpy.create_node('sender', context=ctx, namespace='/sdbm1')
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(c)
    ex.add_node(aux)
    stop = threading.Event()
    reported = []
    aux.create_subscription(
        DiagnosticArray, '/diagnostics',
        lambda m: reported.extend(
            int(kv.value) for st in m.status if st.name.startswith('/sdbm1/controller')
            for kv in st.values if kv.key == 'watchdog_stalls'
        ), DIAG_QOS,
    )
    pv = sender.create_publisher(TwistStamped, 'vehicle/velocity', GRAPH_QOS)
    pc = sender.create_publisher(Vector3Stamped, 'wheel/creep', GRAPH_QOS)

    def send():
        k0 = time.time_ns() // c.period_ns
        t_next = time.monotonic()
        k = 0
        while not stop.is_set():
            v, cr = TwistStamped(), Vector3Stamped()
            t = (k0 + k) * c.period_ns
            v.header.stamp.sec, v.header.stamp.nanosec = divmod(t, 10**9)
            cr.header.stamp = v.header.stamp
            v.twist.linear.x = 10.0
            pv.publish(v)
            pc.publish(cr)
            k += 1
            t_next += c.dt
            time.sleep(max(0.0, t_next - time.monotonic()))

    faults = 0
    th = threading.Thread(target=send, daemon=True)
    try:
        deadline = time.monotonic() + 10.0
        while min(p.get_subscription_count() for p in (pv, pc)) < 1 and (
            time.monotonic() < deadline
        ):
            ex.spin_once(timeout_sec=0.05)
        th.start()
        while not c.measured and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.01)
        assert c.measured
        t_end = time.monotonic() + 0.5  # the loop runs: no fault
        while time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.01)
        assert not c.faults and c.watchdog_stalls == 0
        stalled = []

        def stall_once():
            if not stalled:
                stalled.append(1)
                if silence:
                    stop.set()
                time.sleep(0.2)

        aux.create_timer(0.001, stall_once)
        t_end = time.monotonic() + 2.5  # the stall, then the diagnostics' next report
        while time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.01)
            if 'measurements' in c.faults:
                faults += 1
                c.faults.pop('measurements')
        assert stalled
        return faults, max(reported, default=0)
    finally:
        stop.set()
        if th.is_alive():
            th.join(2.0)
        ex.shutdown()
        for n in (sender, aux, c):
            n.destroy_node()


@pytest.mark.walltime
@pytest.mark.parametrize('ctx', [['-r', '__ns:=/sdbm1']], indirect=True)
def test_a_stall_of_the_process_does_not_raise_a_measurement_fault(ctx):
    """
    The watchdog's first look after a 0.2 s stall is skipped, once, and counted on /diagnostics.

    0.10.0: seen in CI on a host that stole CPU: a 6 ms measurement fault (full, unprotected
    demand) while the plant's samples never paused.  (Without the skip the same stall raises
    that false fault only when the executor happens to run the watchdog's timer before it takes
    the waiting samples: a twin that asserted it failed in CI, so there is none.)
    """
    faults, stalls = _stall_once_with_measurements_flowing(ctx)
    assert faults == 0
    assert stalls == 1


@pytest.mark.walltime
@pytest.mark.parametrize('ctx', [['-r', '__ns:=/sdbm1']], indirect=True)
def test_a_plant_that_falls_silent_during_a_stall_is_still_caught(ctx):
    """The skip is once: measurements that stop with the stall raise the fault at the next look."""
    faults, stalls = _stall_once_with_measurements_flowing(ctx, silence=True)
    assert faults >= 1
    assert stalls == 1


def test_every_qos_event_handler_is_served_a_slice_at_a_time(ctx):
    """
    The lean executor looks at a tenth of the QoS event handlers in each slow pass (issue #19).

    25 publishers that offer best effort, each with a reliable subscription (incompatible QoS,
    an event on both sides): every publisher's handler is called, whichever slice it is in,
    within a few slow passes; and no pass looks at more than its slice.
    """
    from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sdbm_ros.nodes.executor import LeanExecutor
    from std_msgs.msg import String

    n = 25
    got = {}
    node = rclpy.create_node('events', context=ctx)
    best_effort = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
    for i in range(n):
        node.create_publisher(
            String, f'/qos_probe_{i}', best_effort,
            event_callbacks=PublisherEventCallbacks(
                incompatible_qos=lambda ev, i=i: got.setdefault(i, time.monotonic())),
        )
        node.create_subscription(
            String, f'/qos_probe_{i}', lambda m: None,
            QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE),
            event_callbacks=SubscriptionEventCallbacks(incompatible_qos=lambda ev: None),
        )
    ex = LeanExecutor([node])
    looked = []
    slow = ex._spin_slow

    def counting(part=None):
        looked.append(part)
        slow(part)

    ex._spin_slow = counting
    try:
        deadline = time.monotonic() + 10
        while len(got) < n and time.monotonic() < deadline:
            ex.spin_once(10_000_000)
        assert sorted(got) == list(range(n))
        assert looked and all(p is not None for p in looked)  # a slice each pass, never all
        assert len(set(looked)) == min(len(looked), ex.EVENTS_EVERY)
    finally:
        node.destroy_node()


def test_the_shutdown_drain_takes_every_sample_still_queued(ctx):
    """
    What arrived but was not taken when a signal ended the loop is taken (the recorder's bag).

    0.10.2: seen in CI, a bag without the nodes' final reports, which the launcher had received
    before it stopped the recorder: they sat in the recorder's queue when its loop ended.
    """
    from rclpy.qos import QoSProfile
    from sdbm_ros.nodes.executor import LeanExecutor
    from std_msgs.msg import String

    got = []
    qos = QoSProfile(depth=1000)
    rx = rclpy.create_node('keeper', context=ctx)
    rx.create_subscription(String, '/drain_probe', lambda m: got.append(m.data), qos)
    tx = rclpy.create_node('sender', context=ctx)
    pub = tx.create_publisher(String, '/drain_probe', qos)
    ex = LeanExecutor([rx])
    try:
        deadline = time.monotonic() + 10
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.02)
        assert pub.get_subscription_count() == 1
        for i in range(300):
            pub.publish(String(data=str(i)))
        # no spin before: everything is in the subscription's queue or on its way
        assert ex.drain([rx]) == 300
        assert got == [str(i) for i in range(300)]
        assert ex.drain([rx], quiet=0.02) == 0  # nothing left: it returns after `quiet`
    finally:
        tx.destroy_node()
        rx.destroy_node()


def test_an_in_process_recorder_taps_the_bus_then_takes_dds_when_a_publisher_appears(
    ctx, tmp_path, domain_id
):
    """
    An in-process recorder: every sample from the bus, once; DDS once one comes from outside.

    The bus is this process's (enabled here as a composed process enables it, and restored).
    """
    from rclpy.parameter import Parameter as P
    from rclpy.serialization import serialize_message
    from sdbm_ros.nodes.base import PERIODIC_PUB_QOS
    from sdbm_ros.nodes.executor import LeanExecutor
    from sdbm_ros.nodes.intra import BUS
    from sdbm_ros.nodes.recorder import RecorderNode
    from std_msgs.msg import Header

    topic = '/sdbm1/probe'

    def sample(k):
        return serialize_message(Header(frame_id=str(k)))

    BUS.__init__()
    BUS.enabled = True
    other = rclpy.Context()
    rclpy.init(context=other, domain_id=domain_id)
    try:
        tx = rclpy.create_node('tx', context=ctx)
        pub = tx.create_publisher(Header, topic, PERIODIC_PUB_QOS)
        BUS.add_publisher(pub, emitted=True)  # as SdbmNode.create_publisher does

        def emit(k):  # as SdbmNode.emit does
            if BUS.dds_readers(pub):
                pub.publish(sample(k))
            BUS.deliver(pub, sample(k))

        rec = RecorderNode(context=ctx, parameter_overrides=[
            P('output', value=str(tmp_path / 'bag')), P('discovery_period', value=0.1),
            P('regex', value='^/sdbm1/probe$')])
        ex = LeanExecutor([rec, tx])
        deadline = time.monotonic() + 10
        while topic not in rec.subs and time.monotonic() < deadline:
            ex.spin_once(10_000_000)
        assert rec.subs.get(topic, 'absent') is None and rec.tapped == 1  # from the bus
        for k in range(50):
            emit(k)
        assert not pub.get_subscription_count()  # nobody on DDS: nothing went out there
        # a publisher in another participant (another process, to the graph)
        outside = rclpy.create_node('outside', context=other)
        opub = outside.create_publisher(Header, topic, PERIODIC_PUB_QOS)
        deadline = time.monotonic() + 15
        while (rec.subs.get(topic) is None or pub.get_subscription_count() == 0
               or opub.get_subscription_count() == 0) and time.monotonic() < deadline:
            ex.spin_once(10_000_000)
        assert rec.subs.get(topic) is not None and rec.tapped == 0  # from DDS now
        BUS._readers.clear()  # the next emit looks at the readers at once
        for k in range(50, 80):
            emit(k)
            opub.publish(Header(frame_id=f'o{k}'))
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            ex.spin_once(10_000_000)
        ex.drain([rec])
        rec.on_shutdown()
        outside.destroy_node()
        rec.destroy_node()
        tx.destroy_node()
    finally:
        BUS.__init__()
        other.try_shutdown()
    from mcap.reader import make_reader
    from rclpy.serialization import deserialize_message

    got = []
    for f in sorted((tmp_path / 'bag').glob('*.mcap')):
        with open(f, 'rb') as fh:
            for _, ch, m in make_reader(fh).iter_messages():
                got.append(deserialize_message(m.data, Header).frame_id)
    # every sample once: the bus's 50, then what both publishers sent over DDS (no history of
    # the local one read again when the recorder went to DDS)
    assert got[:50] == [str(k) for k in range(50)]
    assert sorted(got[50:]) == sorted([str(k) for k in range(50, 80)]
                                      + [f'o{k}' for k in range(50, 80)])


def test_a_composed_subscriber_handed_over_to_dds_misses_no_sample_and_gets_none_twice_after(
    ctx, domain_id
):
    """
    A publisher outside the process appears: the subscriber takes DDS, and the bus hands over.

    Until 0.15.3 the bus stopped delivering at once, while the executor waited on the new
    reader only at its next look at the nodes' entities (up to 50 ms): a controller missed its
    inputs for its watchdog and faulted (clean-clone CI, twice).  Here the executor never takes
    that look by itself (slow_period 1 h), and a burst is sent straight after the hand-over
    began, more than the reader keeps (depth 10).
    """
    from rclpy.serialization import serialize_message
    from sdbm_ros.nodes.base import PERIODIC_PUB_QOS, PERIODIC_SUB_QOS
    from sdbm_ros.nodes.executor import LeanExecutor
    from sdbm_ros.nodes.intra import BUS
    from std_msgs.msg import Header

    topic = '/sdbm1/handover_probe'
    BUS.__init__()
    BUS.enabled = True
    other = rclpy.Context()
    rclpy.init(context=other, domain_id=domain_id)
    got = []
    try:
        tx = rclpy.create_node('tx', context=ctx)
        rx = rclpy.create_node('rx', context=ctx)
        tx.create_timer(3600.0, lambda: None)  # a node's timers: the executor's wait set
        pub = tx.create_publisher(Header, topic, PERIODIC_PUB_QOS)
        BUS.add_publisher(pub, emitted=True)

        def cb(data):
            got.append(data)

        BUS.subscribe(rx, topic, cb, lambda callback: rx.create_subscription(
            Header, topic, callback, PERIODIC_SUB_QOS, raw=True))
        entry = BUS._subs[topic][0]
        ex = LeanExecutor([tx, rx], slow_period=3600.0)

        def emit(k):  # as SdbmNode.emit does
            data = serialize_message(Header(frame_id=str(k)))
            if BUS.dds_readers(pub):
                pub.publish(data)
            BUS.deliver(pub, data)

        for k in range(20):
            emit(k)
            ex.spin_once(0)
        BUS.connect()  # every input has a publisher here: nothing to take from DDS
        assert entry.sub is None and len(got) == 20
        outside = rclpy.create_node('outside', context=other)
        opub = outside.create_publisher(Header, topic, PERIODIC_PUB_QOS)
        deadline = time.monotonic() + 15
        while rx.count_publishers(topic) < 2 and time.monotonic() < deadline:
            ex.spin_once(10_000_000)
        BUS.connect()  # as a node's diagnostics timer does
        assert entry.sub is not None
        for k in range(20, 60):  # a burst, no spin between
            emit(k)
        deadline = time.monotonic() + 5
        k = 60
        while not entry.dds and time.monotonic() < deadline:
            emit(k)
            k += 1
            ex.spin_once(1_000_000)
        assert entry.dds, 'the hand-over never ended: the executor did not wait on the new reader'
        n_handover = k
        for k in range(n_handover, n_handover + 30):
            emit(k)
            ex.spin_once(1_000_000)
        o = serialize_message(Header(frame_id='outside'))
        deadline = time.monotonic() + 15
        while o not in got and time.monotonic() < deadline:  # once the reader is discovered
            opub.publish(Header(frame_id='outside'))
            for _ in range(10):
                ex.spin_once(10_000_000)
        outside.destroy_node()
        rx.destroy_node()
        tx.destroy_node()
    finally:
        BUS.__init__()
        other.try_shutdown()
    from rclpy.serialization import deserialize_message

    ids = [deserialize_message(d, Header).frame_id for d in got]
    assert 'outside' in ids  # what the outside publisher sent reaches the subscriber
    local = [int(i) for i in ids if i != 'outside']
    assert sorted(set(local)) == list(range(n_handover + 30))  # not one sample missed
    after = [i for i in local if i >= n_handover]
    assert sorted(after) == list(range(n_handover, n_handover + 30))  # once each after it


def test_a_node_pays_the_first_log_lines_cost_at_start_not_at_its_first_warning(domain_id):
    """
    Issue #21: rclpy's first log call maps every imported module to its file (inspect).

    Paid at a brake's first "rejected a sample", it stalled the brake 50-130 ms while junk
    arrived (its reader overflowed). A fresh process (pytest itself has warmed this one's
    caches): once a node is built, inspect knows the node modules' files, so the first warning
    does not scan.
    """
    import os
    import subprocess
    import sys

    code = (
        'import inspect, os, rclpy\n'
        'from sdbm_ros.nodes import base\n'
        'from sdbm_ros.nodes.actuator import BrakeNode\n'
        'f = inspect.getabsfile(base)\n'
        'before = f in inspect.modulesbyfile\n'
        'rclpy.init()\n'
        'n = BrakeNode()\n'
        'print(before, f in inspect.modulesbyfile)\n'
        'n.destroy_node()\n'
        'rclpy.shutdown()\n'
    )
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id))
    out = subprocess.run(
        [sys.executable, '-c', code], env=env, capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split() == ['False', 'True'], out.stdout
