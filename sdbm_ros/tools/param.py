"""
``sdbm param list|get|set|describe NODE [NAME [VALUE]]`` over the standard parameter services.

Works on any ROS 2 node (what ``ros2 param`` does, which is not on this machine).
Exit codes: 0 done, 1 the node refused the change (its reason is printed),
2 bad input or the node is not there.
"""

from __future__ import annotations

import os
import sys
import time

import yaml

from .argtypes import number
from ..core.errors import SdbmError
from ..core.param_specs import did_you_mean
from ..nodes.middleware import use_package_dds_profile

TYPE_NAMES = {
    1: 'bool',
    2: 'integer',
    3: 'double',
    4: 'string',
    5: 'byte_array',
    6: 'bool_array',
    7: 'integer_array',
    8: 'double_array',
    9: 'string_array',
}


def add_parser(sub) -> None:
    p = sub.add_parser(
        'param',
        help="list, get, set or describe a running node's parameters",
        description="Talk to a running node's parameter services (like `ros2 param`).",
    )
    s = p.add_subparsers(dest='verb', metavar='VERB', required=True)
    for verb, hlp in (
        ('list', 'list parameter names (and values)'),
        ('get', "print one parameter's value"),
        ('set', 'set one parameter (the node may refuse, with a reason)'),
        ('describe', "print a parameter's type, description and range"),
    ):
        q = s.add_parser(verb, help=hlp, description=hlp)
        q.add_argument(
            'node', metavar='NODE', help='fully qualified node name, e.g. /sdbm1/controller'
        )
        if verb != 'list':
            q.add_argument('name', metavar='NAME', help='parameter name, e.g. wsp.K_R')
        if verb == 'set':
            q.add_argument(
                'value', metavar='VALUE', help='new value (YAML syntax: 20000.0, true, speed)'
            )
        q.add_argument(
            '--timeout',
            type=number(0.0, 3600.0, lo_open=True, unit='s'),
            default=10.0,
            help='seconds to wait for the node, and then for its parameter services (default 10)',
        )
        q.set_defaults(func=cmd_param)


def _type_names(reason: str) -> str:
    """Name the types in rcl's refusals, which give numbers ("expected '3' got '4'")."""
    import re

    def name(m):
        code = int(m.group(1))
        return f"'{TYPE_NAMES.get(code, code)}'"

    return re.sub(r"'(\d)'", name, reason)


#: how often _find_node counts the participants bound on this machine [s] (a count binds
#: 240 ports)
COUNT_EVERY_S = 0.5


def _unnamed_endpoints(node) -> int:
    """
    Count the endpoints on the graph whose node is not known yet.

    A participant's endpoints can be discovered before the message that names its nodes: the
    graph is not complete while any endpoint is still ``_NODE_NAME_UNKNOWN_`` (rmw_dds_common).
    """
    n = 0
    for topic, _types in node.get_topic_names_and_types():
        for info in node.get_publishers_info_by_topic(
            topic
        ) + node.get_subscriptions_info_by_topic(topic):
            if info.node_name == '_NODE_NAME_UNKNOWN_':
                n += 1
    return n


#: how long the graph must show nothing new before it counts as complete although a
#: participant bound here was not discovered with endpoints [s] (one without any is never
#: discovered so; other `sdbm param` calls count by their nodes, :func:`_all_seen`)
QUIET_CAP_S = 12.0


def _all_seen(node, here: int | None) -> bool:
    """
    Tell whether every participant bound on this machine (``here``) has been discovered.

    With its endpoints (:func:`sdbm_ros.tools.launch.participants_seen`), this call's own
    participant counted. A count of None (discovery beyond this machine) cannot tell: True.
    Beside a busy loop a participant of the graph was found only after the 4.5 s of quiet
    (CI, 2026-12-21: "/sdbm1/controller is not on the graph; did you mean /sdbm2/controller").
    The other `sdbm param` calls count by their nodes (they have no endpoints).
    """
    from .launch import participants_seen

    # `sdbm param` calls (this one among them) have no endpoints: they count by their nodes
    # on the graph now (calls gone leave it).  Counted as one, five calls at once never
    # matched, and the call answered only after QUIET_CAP_S, once from a graph that had not
    # yet shown the node asked for (seen once in CI: "node /sdbm1/controller is not on the
    # graph" while it ran)
    calls = sum(1 for n, ns in node.get_node_names_and_namespaces()
                if n == 'sdbm_param_cli' and ns == '/')
    return here is None or participants_seen(node, ('sdbm_param_cli',)) + max(calls, 1) >= here


def _find_node(node, fqn: str, timeout: float, domain: int | None = None) -> str | None:
    """
    Return None when ``fqn`` is on the graph, else why not (with a did-you-mean).

    As soon as the graph can tell.

    Discovery of the other participants takes a moment: wait until the node shows up, or until
    the graph is complete and names the node of every endpoint it shows, and not this one (then
    it is not there), or ``timeout``. Complete: no other participant is bound on this machine
    (``domain`` given: counted from their ports, :func:`sdbm_ros.tools.launch.participants_here`),
    or the graph has shown nothing new for 4.5 s and every participant here has been
    discovered (:func:`_all_seen`), or nothing new for ``QUIET_CAP_S``.
    """
    import rclpy

    from .launch import participants_here

    t0 = time.monotonic()
    seen: set[str] = set()
    changed = t0  # when the graph last showed a node it had not shown before
    counted = [-1e9, None]  # when the participants here were counted, and how many
    while time.monotonic() - t0 < timeout:
        rclpy.spin_once(node, timeout_sec=0.05)
        names = {f'{ns.rstrip("/")}/{n}' for n, ns in node.get_node_names_and_namespaces()} - {
            '/sdbm_param_cli'
        }
        if fqn in names:
            return None
        if names - seen:
            seen |= names
            changed = time.monotonic()
        quiet = time.monotonic() - changed
        if domain is not None and time.monotonic() - counted[0] >= COUNT_EVERY_S:
            counted[:] = [time.monotonic(), participants_here(domain)]
        # no other participant bound on this machine: nothing can be there (0.12.0 waited for
        # its whole --timeout). Otherwise Fast DDS announces a participant every 3 s
        # (measured): once the graph has shown nothing new for longer than that, and every
        # participant here has shown its endpoints, it is complete. (The quiet alone was
        # too short beside a busy loop; the count alone, of the nodes seen since the start,
        # answered a typo early: the nodes of `sdbm param` calls gone count as seen. CI)
        alone = counted[1] is not None and counted[1] <= 1
        if not alone and bool(seen) and 4.5 < quiet <= QUIET_CAP_S and domain is not None:
            # counted again now (not up to COUNT_EVERY_S ago): the other calls' nodes
            # (_all_seen) are those on the graph now.  CI, 2026-12-25: one of five calls at once
            # answered "node /sdbm1/controller is not on the graph; did you mean
            # '/sdbm2/driver'"; the path is not proven (a call that has ended frees its ports at
            # once but may still show its node for a moment, and stand in for a participant
            # not yet discovered)
            counted[:] = [time.monotonic(), participants_here(domain)]
        complete = alone or (bool(seen) and (
            quiet > QUIET_CAP_S or (quiet > 4.5 and _all_seen(node, counted[1]))))
        if complete:
            if _unnamed_endpoints(node):
                continue  # a participant's node list is still on its way
            return f'node {fqn} is not on the graph' + did_you_mean(fqn, seen)
    if seen:
        return f'node {fqn} not found within {timeout:g} s' + did_you_mean(fqn, seen)
    return f'node {fqn} not found (no node on ROS_DOMAIN_ID within {timeout:g} s)'


def _value_of(pv):
    from rclpy.parameter import parameter_value_to_python

    return parameter_value_to_python(pv)


def cmd_param(args) -> int:
    import rclpy
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    if not args.node.startswith('/'):
        raise SdbmError(
            f'NODE must be a fully qualified name like /sdbm1/controller, got {args.node!r}'
        )
    use_package_dds_profile()
    rclpy.init(args=['--ros-args', '--disable-rosout-logs'])
    node = Node('sdbm_param_cli', enable_rosout=False, start_parameter_services=False)
    rc = 1
    try:
        rc = _param(args, node, rclpy, Parameter, AsyncParameterClient)
    except SdbmError as exc:
        print(f'sdbm param: error: {exc}', file=sys.stderr)
        rc = 2
    except KeyboardInterrupt:
        rc = 130
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        # a one-shot command: its answer is out, and the DDS goodbye sent; the interpreter's own
        # finalization (the rclpy wheels' DDS threads behind it) is skipped: a call ended in
        # SIGSEGV twice in this session's runs with five at once
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(rc)


def _param(args, node, rclpy, Parameter, AsyncParameterClient) -> int:
    # the participants here can be counted when discovery stays on this machine (unset, ROS 2
    # discovers the subnet, whose participants no port here shows)
    local = os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE') == 'LOCALHOST'
    domain = int(os.environ.get('ROS_DOMAIN_ID', '0') or 0) if local else None
    missing = _find_node(node, args.node, args.timeout, domain)
    if missing:
        print(f'sdbm param: {missing}', file=sys.stderr)
        return 2
    cli = AsyncParameterClient(node, args.node)
    if not cli.wait_for_services(timeout_sec=args.timeout):
        print(
            f'sdbm param: node {args.node} not found (no parameter services within '
            f'{args.timeout:g} s)',
            file=sys.stderr,
        )
        return 2

    def call(make):
        # a request can go unanswered on a loaded graph (seen once in many runs): ask again,
        # the whole within --timeout
        t_end = time.monotonic() + args.timeout
        while True:
            fut = make()
            left = t_end - time.monotonic()
            rclpy.spin_until_future_complete(node, fut, timeout_sec=min(max(left, 0.1), 3.0))
            if fut.done():
                return fut.result()
            if time.monotonic() >= t_end:
                raise SdbmError(f'{args.node} did not answer within {args.timeout:g} s')

    if args.verb == 'list':
        names = sorted(call(lambda: cli.list_parameters()).result.names)
        values = call(lambda: cli.get_parameters(names)).values
        for n, v in zip(names, values):
            print(f'  {n}: {_value_of(v)!r}')
        return 0

    def no_such_parameter() -> int:
        names = call(lambda: cli.list_parameters()).result.names
        print(
            f'sdbm param: {args.node} has no parameter {args.name!r}'
            + did_you_mean(args.name, names),
            file=sys.stderr,
        )
        return 2

    if args.verb in ('get', 'describe'):
        descs = call(lambda: cli.describe_parameters([args.name])).descriptors
        if not descs or descs[0].type == 0:
            return no_such_parameter()
        if args.verb == 'get':
            print(_value_of(call(lambda: cli.get_parameters([args.name])).values[0]))
            return 0
        d = descs[0]
        print(
            f'Parameter name: {d.name}\n  Type: {TYPE_NAMES.get(d.type, d.type)}\n  '
            f'Description: {d.description}'
        )
        for r in d.floating_point_range:
            print(f'  Range: [{r.from_value}, {r.to_value}]')
        for r in d.integer_range:
            print(f'  Range: [{r.from_value}, {r.to_value}]')
        if d.additional_constraints:
            print(f'  Constraints: {d.additional_constraints}')
        print(f'  Read only: {d.read_only}')
        return 0
    # set
    descs = call(lambda: cli.describe_parameters([args.name])).descriptors
    if not descs or descs[0].type == 0:
        return no_such_parameter()
    try:
        value = yaml.safe_load(args.value)
    except yaml.YAMLError:
        value = args.value
    if descs[0].type == 3 and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)  # "20000" for a double: what the user meant
    if descs[0].type == 4 and not isinstance(value, str):
        value = args.value
    res = call(lambda: cli.set_parameters([Parameter(args.name, value=value)])).results[0]
    if res.successful:
        print(f'Set parameter {args.name} of {args.node} to {value!r}')
        return 0
    print(
        f'sdbm param: {args.node} refused {args.name} = {value!r}: {_type_names(res.reason)}'
        f' ({args.name} is a {TYPE_NAMES.get(descs[0].type, descs[0].type)})'
        if 'type' in res.reason.lower()
        else f'sdbm param: {args.node} refused {args.name} = {value!r}: {res.reason}',
        file=sys.stderr,
    )
    return 1
