"""Tier (b): nodes in this process, with parameter overrides and the shipped YAML."""
import pytest
import rclpy
from rclpy.parameter import Parameter

from sdbm_ros.core.config import config_path
from sdbm_ros.core.errors import ConfigError
from sdbm_ros.core.param_specs import NODE_PARAMS


@pytest.fixture
def ctx(request, domain_id):
    args = getattr(request, "param", [])
    c = rclpy.Context()
    rclpy.init(context=c, args=["--ros-args", *args], domain_id=domain_id)
    yield c
    c.try_shutdown()


def test_every_parameter_is_declared_with_description_unit_and_range(ctx):
    from sdbm_ros.nodes.controller import ControllerNode
    node = ControllerNode(context=ctx)
    try:
        for spec in NODE_PARAMS["controller"]:
            d = node.describe_parameter(spec.name)
            assert d.description and spec.description in d.description
            if spec.type is float and spec.lo is not None:
                assert d.floating_point_range[0].from_value == spec.lo
                assert d.floating_point_range[0].to_value == spec.hi
        assert node.describe_parameter("rate_hz").read_only
    finally:
        node.destroy_node()


def test_out_of_range_and_inconsistent_sets_are_refused_with_a_reason(ctx):
    from sdbm_ros.nodes.controller import ControllerNode
    node = ControllerNode(context=ctx)
    try:
        before = node.cfg
        r = node.set_parameters([Parameter("s_ref", value=1.5)])[0]
        assert not r.successful and "s_ref" in r.reason
        r = node.set_parameters([Parameter("wsp.T", value=0.2)])[0]  # T_V = 0.13
        assert not r.successful and "T_V > T" in r.reason
        assert node.cfg is before  # nothing half-applied
        # an atomic change of two parameters that are only consistent together
        r = node.set_parameters_atomically([Parameter("wsp.T_V", value=0.4), Parameter("wsp.T", value=0.2)])
        assert r.successful
        assert node.cfg[0].wsp.T_V == 0.4 and node.cfg[0].wsp.T == 0.2
    finally:
        node.destroy_node()


@pytest.mark.parametrize("ctx", [["--params-file", str(config_path("sdbm.yaml"))]], indirect=True)
def test_shipped_yaml_is_what_the_nodes_run_with(ctx):
    from sdbm_ros.nodes.actuator import BrakeNode
    from sdbm_ros.nodes.controller import ControllerNode
    from sdbm_ros.nodes.plant import PlantNode
    nodes = [ControllerNode(context=ctx), BrakeNode(context=ctx), PlantNode(context=ctx)]
    try:
        c, b, p = nodes
        assert c.cfg[0].wsp.K_R == 62000.0 and c.cfg[0].wsp.schedule == "speed"
        assert b.cfg.lag.tau == 0.07 and b.cfg.failsafe == "demand"
        assert p.cfg.vehicle.lam == 1.1 and p.cfg.vehicle.n == 4
    finally:
        for n in nodes:
            n.destroy_node()


@pytest.mark.parametrize("ctx", [["-p", "wsp.T:=0.5"]], indirect=True)
def test_inconsistent_start_up_parameters_name_the_node_and_rule(ctx):
    from sdbm_ros.nodes.controller import ControllerNode
    with pytest.raises(ConfigError, match=r"controller.*T_V > T"):
        ControllerNode(context=ctx)


@pytest.mark.parametrize("ctx", [["-r", "__ns:=/sdbm7"]], indirect=True)
def test_topics_are_relative_to_the_namespace(ctx):
    from sdbm_ros.nodes.plant import PlantNode
    node = PlantNode(context=ctx)
    try:
        names = {n for n, _ in node.get_publisher_names_and_types_by_node("plant", "/sdbm7")}
        assert {"/sdbm7/vehicle/velocity", "/sdbm7/wheel/velocity", "/sdbm7/wheel/creep"} <= names
    finally:
        node.destroy_node()
