"""
``sdbm topic list|echo|hz``: the usual look at a running graph, over rclpy.

The PyPI install of ROS 2 has no ``ros2`` CLI; these three do what ``ros2 topic list``,
``ros2 topic echo`` and ``ros2 topic hz`` do, on any ROS 2 graph of the domain
(``ROS_DOMAIN_ID``).  A full ROS 2 install adds the rest of ``ros2`` (``ros2 topic pub``,
``ros2 node info``, ``ros2 bag``, ``ros2 launch``...), which work on this package's graph too.

The subscription takes its QoS from the topic's publishers, as ``ros2 topic echo`` does:
reliable and transient-local only when every publisher offers it (so a latched state such as
``controller/mode`` is heard at once), best-effort and volatile otherwise.

``--timeout`` bounds the wait for the graph, the topic and (``echo``) its first message, counted
from the start of the command; a DDS that does not answer at all cannot hold the command
beyond it either (a watchdog ends it ``WATCHDOG_GRACE_S`` later).

Exit codes: 0 done; 2 bad input, or the topic has no publisher (``echo``: no message) within
``--timeout``; 130 interrupted (Ctrl-C, which is also how ``echo`` and ``hz`` without a limit
end).
"""

from __future__ import annotations

import importlib
import math
import os
import sys
import time

from .argtypes import count, number
from ..core.errors import SdbmError
from ..core.param_specs import did_you_mean
from ..nodes.middleware import use_package_dds_profile

#: this tool's node name (left out of what it discovers)
NODE_NAME = 'sdbm_topic_cli'


def add_parser(sub) -> None:
    p = sub.add_parser(
        'topic',
        help='list the topics of a running graph, print or time one (like `ros2 topic`)',
        description=__doc__.split('\n\n')[1].replace('\n', ' '),
    )
    s = p.add_subparsers(dest='verb', metavar='VERB', required=True)
    timeout = {
        'type': number(0.0, 3600.0, lo_open=True, unit='s'), 'default': 5.0,
        'help': 'seconds to wait for the graph, the topic and (echo) its first message '
                '(default 5)',
    }
    q = s.add_parser('list', help='the topics on the graph', description='The topics on the '
                     'graph, once discovery has found every participant on this machine.')
    q.add_argument('-t', '--show-types', action='store_true', help='with their message types')
    q.add_argument('--timeout', **timeout)
    q.set_defaults(func=cmd_topic)
    q = s.add_parser('echo', help="print a topic's messages (YAML, --- between them)",
                     description="Print a topic's messages as YAML, --- between them, until "
                     'Ctrl-C, --once or -n.')
    q.add_argument('topic', metavar='TOPIC', help='topic name, e.g. /sdbm1/controller/mode')
    q.add_argument('--once', action='store_true', help='the first message only')
    q.add_argument('-n', type=count(1, 10**9), default=None,
                   help='stop after this many messages')
    q.add_argument('--timeout', **timeout)
    q.set_defaults(func=cmd_topic)
    q = s.add_parser('hz', help="a topic's rate, once a second",
                     description="A topic's average rate over the last --window messages and "
                     'the min/max/std dev of their periods, once a second, until Ctrl-C or '
                     "--duration (receive times; with a header, the stamps' period too).")
    q.add_argument('topic', metavar='TOPIC', help='topic name, e.g. /sdbm1/wheel/creep')
    q.add_argument('--window', type=count(2, 10**6), default=1000,
                   help='messages the figures cover (default 1000)')
    q.add_argument('--duration', type=number(0.0, 10**6, lo_open=True, unit='s'),
                   default=None, help='stop after this many seconds')
    q.add_argument('--timeout', **timeout)
    q.set_defaults(func=cmd_topic)


def message_class(type_name: str):
    """Return the message class of ``pkg/msg/Type`` (an installed interface package)."""
    try:
        pkg, kind, name = type_name.split('/')
        return getattr(importlib.import_module(f'{pkg}.{kind}'), name)
    except (ValueError, ImportError, AttributeError):
        raise SdbmError(f'message type {type_name} is not installed here') from None


def plain(msg):
    """Return a message as plain data (dicts, lists, numbers, strings) for YAML."""
    if hasattr(msg, 'get_fields_and_field_types'):
        return {f: plain(getattr(msg, f)) for f in msg.get_fields_and_field_types()}
    if isinstance(msg, (bytes, bytearray)):
        return list(msg)
    if hasattr(msg, 'tolist'):  # numpy arrays of the array fields
        return msg.tolist()
    if isinstance(msg, (list, tuple)):
        return [plain(x) for x in msg]
    if isinstance(msg, float) and not math.isfinite(msg):
        return str(msg)
    return msg


#: the watchdog ends a command that is still waiting this long after its --timeout [s] (a DDS
#: that never returns from a call; seen once in CI: an echo of a latched topic gave no output
#: and no exit for 120 s under a --timeout of 60 s)
WATCHDOG_GRACE_S = 10.0

#: `sdbm topic list` returns once the graph has shown nothing new for this long [s]: Fast DDS's
#: periodic announcement (3 s), after which a participant has said all it will
QUIET_S = 3.0
#: ... and at the latest after this long without news, even if not every participant bound on
#: this machine has been seen with endpoints (one between its rclpy.init and its first node, or
#: a DDS participant that is no ROS node, never shows any) [s]
STILL_S = 2 * QUIET_S


def _discover(node, rclpy, timeout: float, expected: int | None, topic: str | None = None):
    """
    Spin until discovery is complete or ``topic`` has a publisher; at most ``timeout``.

    Complete: every other participant on this machine (counted from its bound port before
    this node took one, :func:`sdbm_ros.tools.launch.participants_here`) has been seen with
    its named endpoints, and the graph has shown nothing new for ``QUIET_S``; or the graph has
    shown nothing new for ``STILL_S``.
    """
    from .launch import participants_seen

    t0 = time.monotonic()
    last, changed = None, t0
    if not expected:
        # no other participant bound here when this one started: the graph may be starting
        # beside it (seen in a test: `topic list` printed only /parameter_events of a running
        # graph); look until it has shown nothing new for QUIET_S
        expected = None
    while time.monotonic() - t0 < timeout:
        rclpy.spin_once(node, timeout_sec=0.05)
        if topic is not None and node.get_publishers_info_by_topic(topic):
            return
        if topic is None:
            now = sorted(node.get_topic_names_and_types())
            if now != last:
                last, changed = now, time.monotonic()
            # every participant seen is not every endpoint seen: each node's /parameter_events
            # can come first (seen in CI: the list held only /parameter_events while the 11
            # processes of a graph were seen), so the list must also have stood still for
            # QUIET_S (1 s was too short on a loaded machine: seen in CI).  The count takes in
            # this participant (its own node is in the graph at once) and every other `sdbm
            # topic` alongside, whose nodes share this one's name: leaving them out by name
            # made a list beside a `topic hz` wait for its whole --timeout, and a 60 s wait
            # outlived the graph it was to list (seen in CI)
            quiet = time.monotonic() - changed
            if quiet > STILL_S or quiet > QUIET_S and (
                expected is None or participants_seen(node, ()) >= expected + 1
            ):
                return


def _qos(infos):
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    rel = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
    tl = all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=10,
        reliability=ReliabilityPolicy.RELIABLE if rel else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if tl else DurabilityPolicy.VOLATILE,
    )


def cmd_topic(args) -> int:
    import rclpy
    from rclpy.node import Node

    from .launch import participants_here

    topic = getattr(args, 'topic', None)
    if topic is not None and not topic.startswith('/'):
        raise SdbmError(f'TOPIC must be a full name like /sdbm1/wheel/creep, got {topic!r}')
    args.t_start = time.monotonic()
    args.waiting = _watchdog(args)
    expected = participants_here(int(os.environ.get('ROS_DOMAIN_ID', '0') or 0))
    use_package_dds_profile()
    rclpy.init(args=['--ros-args', '--disable-rosout-logs'])
    node = Node(NODE_NAME, enable_rosout=False, start_parameter_services=False)
    rc = 1
    try:
        rc = _topic(args, node, rclpy, expected)
    except SdbmError as exc:
        print(f'sdbm topic: error: {exc}', file=sys.stderr)
        rc = 2
    except KeyboardInterrupt:
        rc = 130
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(rc)  # as sdbm param: a one-shot command skips the DDS threads' finalization


def _watchdog(args):
    """
    Start the watchdog of the wait; return the event that tells it the wait is over.

    Still waiting ``WATCHDOG_GRACE_S`` after ``--timeout``: one line on stderr, exit 2.
    """
    import threading

    over = threading.Event()

    def watch():
        if not over.wait(args.timeout + WATCHDOG_GRACE_S):
            what = 'a message on ' + args.topic if args.verb == 'echo' else (
                args.topic if args.verb == 'hz' else 'the graph')
            print(f'sdbm topic: error: still waiting for {what} {WATCHDOG_GRACE_S:g} s after '
                  f'--timeout {args.timeout:g} s: the DDS layer does not answer', file=sys.stderr,
                  flush=True)
            os._exit(2)

    threading.Thread(target=watch, name='sdbm-topic-watchdog', daemon=True).start()
    return over


def _topic(args, node, rclpy, expected) -> int:
    import yaml

    if args.verb == 'list':
        _discover(node, rclpy, args.timeout - (time.monotonic() - args.t_start), expected)
        args.waiting.set()
        for name, types in sorted(node.get_topic_names_and_types()):
            print(f'{name} [{", ".join(types)}]' if args.show_types else name, flush=True)
        return 0
    _discover(node, rclpy, args.timeout - (time.monotonic() - args.t_start), expected,
              args.topic)
    infos = node.get_publishers_info_by_topic(args.topic)
    if not infos:
        known = [n for n, _ in node.get_topic_names_and_types()]
        raise SdbmError(
            f'topic {args.topic} has no publisher on ROS_DOMAIN_ID='
            f'{os.environ.get("ROS_DOMAIN_ID", "0")} within {args.timeout:g} s'
            + did_you_mean(args.topic, known)
        )
    cls = message_class(infos[0].topic_type)
    got: list = []
    sub = node.create_subscription(cls, args.topic, got.append, _qos(infos))
    if args.verb == 'echo':
        limit = 1 if args.once else args.n
        done = 0
        while limit is None or done < limit:
            rclpy.spin_once(node, timeout_sec=0.1)
            if not done and not got and time.monotonic() - args.t_start > args.timeout:
                raise SdbmError(
                    f'no message on {args.topic} within {args.timeout:g} s '
                    f'({len(node.get_publishers_info_by_topic(args.topic))} publisher(s) on the '
                    f'graph, {sub.get_publisher_count()} matched to this subscription)'
                )
            if got:
                args.waiting.set()
            while got and (limit is None or done < limit):
                print(yaml.safe_dump(plain(got.pop(0)), sort_keys=False, width=100).rstrip())
                print('---', flush=True)
                done += 1
        return 0
    args.waiting.set()
    return _hz(args, node, rclpy, got)


def _hz(args, node, rclpy, got) -> int:
    import numpy as np

    rx: list[float] = []
    stamps: list[float] = []
    t0 = time.monotonic()
    t_print = t0 + 1.0
    while args.duration is None or time.monotonic() - t0 < args.duration:
        rclpy.spin_once(node, timeout_sec=0.05)
        now = time.monotonic()
        for m in got:
            rx.append(now)
            h = getattr(m, 'header', None)
            if h is not None:
                stamps.append(h.stamp.sec + h.stamp.nanosec * 1e-9)
        got.clear()
        del rx[:-args.window]
        del stamps[:-args.window]
        if now >= t_print:
            t_print += 1.0
            if len(rx) < 2:
                print('no new messages', flush=True)
                continue
            d = np.diff(rx)
            line = (f'average rate: {1.0 / d.mean():.3f} Hz\n\tmin: {d.min():.4f}s max: '
                    f'{d.max():.4f}s std dev: {d.std():.5f}s window: {len(rx)}')
            if len(stamps) >= 2:
                ds = np.diff(stamps)
                line += f'\n\tstamps: mean period {ds.mean():.5f}s, max {ds.max():.5f}s'
            print(line, flush=True)
    return 0
