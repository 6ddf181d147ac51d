"""``sdbm param list|get|set|describe NODE [NAME [VALUE]]`` over the standard parameter services.

Works on any ROS 2 node (what ``ros2 param`` does, which is not on this machine).
Exit codes: 0 done, 1 the node refused the change (its reason is printed),
2 bad input or the node is not there.
"""
from __future__ import annotations

import sys

import yaml

from ..core.errors import SdbmError

TYPE_NAMES = {1: "bool", 2: "integer", 3: "double", 4: "string", 5: "byte_array", 6: "bool_array",
              7: "integer_array", 8: "double_array", 9: "string_array"}


def add_parser(sub) -> None:
    p = sub.add_parser("param", help="list, get, set or describe a running node's parameters",
                       description="Talk to a running node's parameter services (like `ros2 param`).")
    s = p.add_subparsers(dest="verb", metavar="VERB", required=True)
    for verb, hlp in (("list", "list parameter names (and values)"), ("get", "print one parameter's value"),
                      ("set", "set one parameter (the node may refuse, with a reason)"),
                      ("describe", "print a parameter's type, description and range")):
        q = s.add_parser(verb, help=hlp, description=hlp)
        q.add_argument("node", metavar="NODE", help="fully qualified node name, e.g. /sdbm1/controller")
        if verb != "list":
            q.add_argument("name", metavar="NAME", help="parameter name, e.g. wsp.K_R")
        if verb == "set":
            q.add_argument("value", metavar="VALUE", help="new value (YAML syntax: 20000.0, true, speed)")
        q.add_argument("--timeout", type=float, default=5.0, help="seconds to wait for the node (default 5)")
        q.set_defaults(func=cmd_param)


def _value_of(pv):
    from rclpy.parameter import parameter_value_to_python

    return parameter_value_to_python(pv)


def cmd_param(args) -> int:
    import rclpy
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    if not args.node.startswith("/"):
        raise SdbmError(f"NODE must be a fully qualified name like /sdbm1/controller, got {args.node!r}")
    rclpy.init(args=["--ros-args", "--disable-rosout-logs"])
    node = Node("sdbm_param_cli", enable_rosout=False, start_parameter_services=False)
    try:
        cli = AsyncParameterClient(node, args.node)
        if not cli.wait_for_services(timeout_sec=args.timeout):
            print(f"sdbm param: node {args.node} not found (no parameter services within {args.timeout:g} s)",
                  file=sys.stderr)
            return 2

        def call(fut):
            rclpy.spin_until_future_complete(node, fut, timeout_sec=args.timeout)
            if not fut.done():
                raise SdbmError(f"{args.node} did not answer within {args.timeout:g} s")
            return fut.result()

        if args.verb == "list":
            names = sorted(call(cli.list_parameters()).result.names)
            values = call(cli.get_parameters(names)).values
            for n, v in zip(names, values):
                print(f"  {n}: {_value_of(v)!r}")
            return 0
        if args.verb in ("get", "describe"):
            descs = call(cli.describe_parameters([args.name])).descriptors
            if not descs or descs[0].type == 0:
                print(f"sdbm param: {args.node} has no parameter {args.name!r}", file=sys.stderr)
                return 2
            if args.verb == "get":
                print(_value_of(call(cli.get_parameters([args.name])).values[0]))
                return 0
            d = descs[0]
            print(f"Parameter name: {d.name}\n  Type: {TYPE_NAMES.get(d.type, d.type)}\n  Description: {d.description}")
            for r in d.floating_point_range:
                print(f"  Range: [{r.from_value}, {r.to_value}]")
            for r in d.integer_range:
                print(f"  Range: [{r.from_value}, {r.to_value}]")
            if d.additional_constraints:
                print(f"  Constraints: {d.additional_constraints}")
            print(f"  Read only: {d.read_only}")
            return 0
        # set
        descs = call(cli.describe_parameters([args.name])).descriptors
        if not descs or descs[0].type == 0:
            print(f"sdbm param: {args.node} has no parameter {args.name!r}", file=sys.stderr)
            return 2
        try:
            value = yaml.safe_load(args.value)
        except yaml.YAMLError:
            value = args.value
        if descs[0].type == 3 and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)  # "20000" for a double: what the user meant
        if descs[0].type == 4 and not isinstance(value, str):
            value = args.value
        res = call(cli.set_parameters([Parameter(args.name, value=value)])).results[0]
        if res.successful:
            print(f"Set parameter {args.name} of {args.node} to {value!r}")
            return 0
        print(f"sdbm param: {args.node} refused {args.name} = {value!r}: {res.reason}", file=sys.stderr)
        return 1
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
