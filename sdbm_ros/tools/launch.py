"""
``sdbm launch``: bring up N SDBMs (what ``ros2 launch`` would do, without launch_ros).

Simulated time is the default: each plant owns its SDBM's clock and the
nodes run in lockstep (docs/interface.md), so every tick is computed and a
run is reproducible; ``--wall-time`` runs them against the wall clock.
Each node runs as its own process (or, with ``--composed``, the nodes of one
SDBM in one process), in the namespace ``/sdbmI``,
with the shipped parameter file, the user's ``--params`` file, and the
scenario's rail condition and initial speed on top.  The drivers start their
scenarios once their loops are connected; the launcher ends the run when
every driver reports ``finished`` (or at ``--duration``, or on Ctrl-C/SIGTERM)
by sending SIGINT to every process.  Exit code: 0 on a clean run, 1 if a
process died or failed to stop, 2 for bad input, 130 on Ctrl-C.
"""

from __future__ import annotations

from dataclasses import dataclass
import os
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import time

import yaml

from .argtypes import number, SECONDS
from ..core.config import config_path
from ..core.errors import ConfigError
from ..core.param_specs import check_node_configs, read_params_files
from ..core.scenario import load_scenario, node_overrides, ros_params_sections
from ..core.schedule import SHUTDOWN_GRACE_S
from ..nodes import realtime
from ..nodes.middleware import use_package_dds_profile

NODES = ('plant', 'brake', 'drive', 'controller', 'driver')
#: a whole vehicle's SDBMs: the plants' part is the vehicle simulator's
SDBM_NODES = ('brake', 'drive', 'controller', 'driver')


def add_parser(sub) -> None:
    p = sub.add_parser(
        'launch',
        help='start the SDBM graph: every node of N SDBMs, with a scenario',
        description='Start plant, brake, drive, controller and driver for each of N SDBMs '
        '(namespaces /sdbm1 ... /sdbmN), run a scenario and shut down cleanly.',
    )
    p.add_argument(
        '--sdbms',
        type=int,
        default=None,
        help='number of SDBMs (default 1; with --vehicle: vehicle.n of the parameters)',
    )
    p.add_argument(
        '--vehicle',
        action='store_true',
        help='a whole vehicle: one simulator for the body and every wheel (/vehicle/vehicle: '
        'wheel positions, track, rail conditioning, sensors), the reference-speed estimator '
        '(/vehicle/estimator), and per SDBM brake, drive, controller and driver; the '
        'controllers read the estimate',
    )
    p.add_argument(
        '--true-speed',
        action='store_true',
        help="with --vehicle: the controllers read the simulator's true speed and creep (the "
        "paper's assumption), no estimator",
    )
    p.add_argument(
        '--radar', action='store_true', help='with --vehicle: the vehicle has a Doppler radar'
    )
    p.add_argument(
        '--scenario', default='fig6', help='shipped scenario name or scenario YAML (default fig6)'
    )
    p.add_argument('--params', default=None, help='parameter YAML on top of config/sdbm.yaml')
    p.add_argument(
        '--duration', type=SECONDS, default=None, help='stop after this many wall seconds'
    )
    p.add_argument(
        '--composed',
        action='store_true',
        help='one process per SDBM (all five nodes on one executor); with --vehicle, the whole '
        'vehicle in one process',
    )
    p.add_argument(
        '--no-intra-process',
        action='store_true',
        help='with --composed: the nodes of a process exchange their samples through DDS only, '
        'as between processes (default: in-process as well, docs/interface.md#qos)',
    )
    clock = p.add_mutually_exclusive_group()
    clock.add_argument(
        '--sim-time',
        dest='sim_time',
        action='store_true',
        default=True,
        help="simulated time (the default): each plant owns its SDBM's /clock; every tick is "
        'computed, however loaded the machine, and runs are reproducible',
    )
    clock.add_argument(
        '--wall-time',
        dest='sim_time',
        action='store_false',
        help='run against the wall clock (timing studies, hardware in the loop): a loaded '
        'machine makes nodes miss ticks',
    )
    p.add_argument(
        '--rt-priority',
        type=int,
        default=None,
        metavar='N',
        help='with --wall-time: the SCHED_FIFO priority of every node process (1-99, 0: the '
        f'default scheduler; default {realtime.DEFAULT_PRIORITY}, or SDBM_RT_PRIORITY if set): '
        "other programs on the machine then cannot delay the plant's ticks; where the system "
        'refuses it the run goes on without (nodes/realtime.py)',
    )
    p.add_argument(
        '--bag-time',
        choices=('stamp', 'receive'),
        default=None,
        help="with --record, the bag's timeline: 'stamp' (the default in simulated time: the "
        "simulated clock, as Foxglove and PlotJuggler then show it) or 'receive' (the wall "
        'clock at reception, the default in wall time)',
    )
    p.add_argument(
        '--real-time-factor',
        type=number(0.0),
        default=1.0,
        help='with --sim-time: simulated s per wall s (default 1; 0 = as fast as the graph '
        'answers, which a recorder or an observer on a machine with few cores may not follow '
        'without losses: the bag check then says so)',
    )
    p.add_argument(
        '--record',
        metavar='DIR',
        default=None,
        help='record every topic to a rosbag2 MCAP bag in DIR',
    )
    p.add_argument(
        '--log-dir',
        default=None,
        help='where node output goes (default: a temp dir; kept on failure)',
    )
    p.add_argument('--quiet', action='store_true', help='less output')
    p.set_defaults(func=cmd_launch)


@dataclass
class Proc:
    name: str
    popen: subprocess.Popen
    log: Path


def _node_cmd(name: str) -> list[str]:
    return [sys.executable, '-m', 'sdbm_ros.nodes', name]


def build_commands(args, run_dir: Path) -> list[tuple[str, list[str]]]:
    """Validate the inputs and return (label, argv) of every process to start."""
    sc = load_scenario(args.scenario)
    base = config_path('sdbm.yaml')
    files = [base]
    if args.params:
        if not Path(args.params).exists():
            raise ConfigError(f'--params: {args.params}: no such file')
        files.append(Path(args.params).resolve())
    # fail here, with the field named, not in six processes
    vals = read_params_files(files)
    check_node_configs(vals)
    vehicle = getattr(args, 'vehicle', False)
    if args.sdbms is None:
        args.sdbms = int(vals['plant']['vehicle.n']) if vehicle else 1
    if args.sdbms < 1 or args.sdbms > 64:
        raise ConfigError(f'--sdbms must be between 1 and 64, got {args.sdbms}')
    if vehicle and args.sdbms != vals['plant']['vehicle.n']:
        raise ConfigError(
            f'--vehicle: --sdbms {args.sdbms} but vehicle.n = {vals["plant"]["vehicle.n"]} in '
            'the parameters: a whole vehicle simulates every SDBM (set vehicle.n in --params)'
        )
    if not vehicle and (getattr(args, 'true_speed', False) or getattr(args, 'radar', False)):
        raise ConfigError('--true-speed and --radar go with --vehicle')
    if getattr(args, 'no_intra_process', False) and not args.composed:
        raise ConfigError('--no-intra-process goes with --composed (separate processes use DDS)')
    nodes = sdbm_nodes(vehicle)
    rates = {n: vals[n]['rate_hz'] for n in nodes}
    if args.sim_time and len(set(rates.values())) > 1:
        raise ConfigError(
            'simulated time runs the nodes in lockstep and needs one rate_hz for all of them, got '
            f'{rates}'
        )
    scenario_file = sc.source if sc.source else args.scenario
    estimate = vehicle and not getattr(args, 'true_speed', False)
    over = ros_params_sections(
        node_overrides(
            sc,
            scenario_file,
            sim_time=args.sim_time,
            real_time_factor=args.real_time_factor,
            record=bool(args.record),
            vehicle={
                'sdbms': args.sdbms,
                'plant': vals['plant'],
                'estimate': estimate,
                'radar': bool(getattr(args, 'radar', False)),
            }
            if vehicle
            else None,
        )
    )
    over_file = run_dir / 'launch_overrides.yaml'
    over_file.write_text(yaml.safe_dump(over, sort_keys=False))
    files.append(over_file)
    params = [a for f in files for a in ('--params-file', str(f))]
    cmds = []
    intra = ['--no-intra-process'] if getattr(args, 'no_intra_process', False) else []
    if vehicle:
        # one clock for the whole vehicle; every node in its own namespace
        clock = ['-r', '/clock:=/vehicle/clock'] if args.sim_time else []
        if args.composed:
            return [
                (
                    '/vehicle/vehicle_graph',
                    _node_cmd('vehicle_graph')
                    + ['--sdbms', str(args.sdbms)]
                    + (['--estimator'] if estimate else [])
                    + intra
                    + ['--ros-args', *params, *clock],
                )
            ]
        sim = ['vehicle'] + (['estimator'] if estimate else [])
        cmds.extend(
            (
                f'/vehicle/{n}',
                _node_cmd(n) + ['--ros-args', '-r', '__ns:=/vehicle', *params, *clock],
            )
            for n in sim
        )
        for i in range(1, args.sdbms + 1):
            ns = f'/sdbm{i}'
            ros = ['--ros-args', '-r', f'__ns:={ns}', *params, *clock]
            cmds.extend((f'{ns}/{n}', _node_cmd(n) + ros) for n in SDBM_NODES)
        return cmds
    for i in range(1, args.sdbms + 1):
        ns = f'/sdbm{i}'
        ros = ['--ros-args', '-r', f'__ns:={ns}', *params]
        if args.sim_time:
            ros += ['-r', f'/clock:={ns}/clock']  # one simulated clock per SDBM
        # where this SDBM sits along the vehicle (a track's patch reaches the trailing wheels
        # later)
        wheel = (
            ['-p', f'position_offset:={float(sc.wheel_position(i))!r}']
            if sc.wheel_positions
            else []
        )
        if args.composed:
            cmds.append((f'{ns}/sdbm_graph', _node_cmd('sdbm_graph') + intra + ros + wheel))
        else:
            cmds.extend(
                (f'{ns}/{n}', _node_cmd(n) + ros + (wheel if n == 'plant' else [])) for n in NODES
            )
    return cmds


def wall_time_load_warning(args, cores: int) -> str | None:
    """
    Return the warning for a wall-time run this machine cannot keep at its rate (None: it can).

    Measured here at 200 Hz (2026-12-25, fig6, each process's CPU time over 10 s of the run):
    0.48 cores per SDBM as five processes, 0.21-0.23 composed, 0.10-0.11 per SDBM for a
    recorder process (0.30 for four); the composed whole vehicle with its in-process recorder
    0.44 (0.11 per SDBM); at the shipped 200 Hz (the cost is linear in the rate: a --params
    file may change it, the nodes' own figures say). The figures of 2026-12-17 to 12-21
    (0.75, 0.25, 0.27, 0.17) were before the lean executor's later savings.
    A vehicle in one process runs every node on one Python thread: more than 0.75 of a core
    there misses ticks (measured: 8 SDBMs, 47 % of the ticks on time).
    """
    if args.sim_time:
        return None
    vehicle = bool(getattr(args, 'vehicle', False) and args.composed)
    per_sdbm = 0.11 if vehicle else 0.25 if args.composed else 0.5
    if args.record:
        per_sdbm += 0.01 if in_process_recording(args) else 0.1
    need = args.sdbms * per_sdbm
    if vehicle and (not args.record or in_process_recording(args)) and need > 0.75:
        return (
            f'sdbm launch: warning: the one process of this vehicle needs about {need:.1f} '
            'cores in wall time on its one Python thread; nodes will miss ticks (`sdbm bag '
            'check` reports them). --sim-time, which computes every tick.'
        )
    if need > 0.75 * cores:
        return (
            f'sdbm launch: warning: this run needs about {need:.1f} of {cores} cores in wall '
            'time; nodes will miss ticks (`sdbm bag check` reports them). '
            + ('Use --composed, or ' if not args.composed else '')
            + '--sim-time, which computes every tick.'
        )
    return None


def in_process_recording(args) -> bool:
    """
    Whether the recorder runs inside the graph's process: a composed whole vehicle (one process).

    ``--no-intra-process`` keeps it a process of its own, as every other run has.
    """
    return bool(
        getattr(args, 'vehicle', False)
        and args.composed
        and not getattr(args, 'no_intra_process', False)
    )


def sdbm_nodes(vehicle: bool) -> tuple[str, ...]:
    """Return the node names of a run: the SDBMs' own, and the vehicle's."""
    return SDBM_NODES + ('vehicle', 'estimator') if vehicle else NODES


def expected_nodes(args) -> set[str]:
    """Return every node a run has (each reports on /diagnostics)."""
    if getattr(args, 'vehicle', False):
        out = {f'/sdbm{i}/{n}' for i in range(1, args.sdbms + 1) for n in SDBM_NODES}
        out.add('/vehicle/vehicle')
        if not getattr(args, 'true_speed', False):
            out.add('/vehicle/estimator')
        return out
    return {f'/sdbm{i}/{n}' for i in range(1, args.sdbms + 1) for n in NODES}


def _env() -> dict:
    env = dict(os.environ)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')  # discovery stays on this machine
    env.setdefault('PYTHONUNBUFFERED', '1')
    use_package_dds_profile(env)  # the nodes' Fast DDS profile (nodes/middleware.py)
    if not env.get('ROS_DOMAIN_ID'):
        # a domain of the run's own, not the shared default 0: two users (or two runs) on one host
        # do not see each other's graphs; the launcher says which, so ros2 tools can join it
        env['ROS_DOMAIN_ID'] = str(os.getpid() % 90 + 10)
        env['SDBM_DOMAIN_CHOSEN'] = '1'
    return env


def _die_with_parent() -> None:
    """In the child before exec: SIGTERM when the launcher dies, however it dies (Linux prctl)."""
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        PR_SET_PDEATHSIG = 1
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    except (OSError, AttributeError):
        pass  # not Linux: the process group and the launcher's signal handlers remain


def _check_args(args) -> None:
    if args.record:
        bag = Path(args.record)
        if bag.exists() and not bag.is_dir():
            raise ConfigError(f'--record {bag}: exists and is a file; give a new bag directory')
        if bag.is_dir() and any(bag.iterdir()):
            raise ConfigError(f'--record {bag}: exists and is not empty; give a new bag directory')


def _rt_priority(args, env: dict, overloaded: bool = False) -> str | None:
    """
    Set the nodes' real-time priority in ``env`` (wall time only); return a note for the user.

    Simulated time drops it: a lockstep run at full speed would take both cores from
    everything else on the machine (nodes/realtime.py). So does the default for a wall-time run
    that needs more CPU than this machine has (``overloaded``: :func:`wall_time_load_warning`):
    its real-time threads would leave the rest of the machine, the launcher too, the kernel's
    5 % (measured here: two SCHED_FIFO busy loops left a normal task 7 % of a core); an
    explicit ``--rt-priority`` is the user's, and is warned of.
    """
    if args.rt_priority is not None and not 0 <= args.rt_priority <= 99:
        raise ConfigError(f'--rt-priority must be between 0 and 99, got {args.rt_priority}')
    if args.sim_time:
        if args.rt_priority:
            raise ConfigError(
                '--rt-priority goes with --wall-time (simulated time computes every tick '
                'whatever the load)'
            )
        env.pop(realtime.ENV, None)
        return None
    if args.rt_priority is not None:
        prio = args.rt_priority
    else:
        try:
            prio = realtime.requested(env) if env.get(realtime.ENV, '').strip() else None
        except ConfigError as exc:
            raise ConfigError(f'{exc}; or give --rt-priority') from None
        if prio is None and overloaded:
            env.pop(realtime.ENV, None)
            return (
                'sdbm launch: the nodes run on the default scheduler (no real-time priority): '
                'this run needs more CPU than the machine has, and real-time threads would '
                'starve everything else on it'
            )
        prio = realtime.DEFAULT_PRIORITY if prio is None else prio
    env[realtime.ENV] = str(prio)
    why = realtime.refusal(prio) if prio else None
    if why is None:
        if prio and overloaded:
            return (
                f'sdbm launch: warning: real-time priority {prio} on a run that needs more CPU '
                'than the machine has: other programs (this launcher too) get about 5 % of it'
            )
        return None
    return (
        f'sdbm launch: real-time priority {prio} refused ({why}): the nodes run on the default '
        "scheduler, and the plant's ticks can come late while other programs run (allow "
        'SCHED_FIFO with `ulimit -r` / an rtprio limit, or give --rt-priority 0 to silence this)'
    )


def cmd_launch(args) -> int:
    _check_args(args)
    run_dir = Path(args.log_dir) if args.log_dir else Path(tempfile.mkdtemp(prefix='sdbm_launch_'))
    run_dir.mkdir(parents=True, exist_ok=True)
    cmds = build_commands(args, run_dir)
    warning = wall_time_load_warning(args, os.cpu_count() or 1)
    if warning:
        print(warning, file=sys.stderr)
    env = _env()
    env.setdefault('ROS_LOG_DIR', str(run_dir / 'ros_log'))
    keys = ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_LOG_DIR', 'ROS_DOMAIN_ID')
    os.environ.update({k: env[k] for k in keys})
    say = (lambda *a: None) if args.quiet else (lambda *a: print(*a, flush=True))
    rt_note = _rt_priority(args, env, overloaded=bool(warning))
    if rt_note:
        print(rt_note, file=sys.stderr)
    if env.pop('SDBM_DOMAIN_CHOSEN', None):
        say(
            f'ROS_DOMAIN_ID was not set: this run uses {env["ROS_DOMAIN_ID"]} '
            f'(export ROS_DOMAIN_ID={env["ROS_DOMAIN_ID"]} to reach it with ros2 or sdbm param)'
        )
    if args.record and in_process_recording(args):
        # the whole vehicle in one process: its recorder is a node of it and takes the samples
        # as they are sent (nodes/composed.in_process_recorder), not over DDS (issue #19)
        bag = Path(args.record)
        log_time = getattr(args, 'bag_time', None) or ('stamp' if args.sim_time else 'receive')
        label, argv = cmds[0]
        at = argv.index('--ros-args')
        cmds[0] = (
            label,
            argv[:at] + ['--record', str(bag.resolve()), '--log-time', log_time] + argv[at:],
        )
    elif args.record:
        bag = Path(args.record)
        # started first, so it subscribes while the nodes come up; stopped last
        # simulated time: the bag's timeline is the simulated clock (--bag-time receive: the wall
        # clock)
        log_time = getattr(args, 'bag_time', None) or ('stamp' if args.sim_time else 'receive')
        cmds.insert(
            0,
            (
                'recorder',
                _node_cmd('recorder')
                + ['--ros-args', '-p', f'output:={bag.resolve()}', '-p', f'log_time:={log_time}'],
            ),
        )
    procs: list[Proc] = []
    stop = {'why': None}
    ending: dict = {}  # what the supervision leaves for after the shutdown (_supervise)

    def on_signal(signum, _frame):
        stop['why'] = 'interrupted' if signum == signal.SIGINT else 'terminated'  # SIGTERM, SIGHUP

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    rc = 0
    # the participants already here (counted before our own takes a port): none needs no
    # discovery wait, some one until each is discovered with its nodes
    others = participants_here(int(os.environ.get('ROS_DOMAIN_ID', '0')))
    first_line = (
        f'sdbm launch: {len(cmds)} process{"" if len(cmds) == 1 else "es"} for '
        f'{args.sdbms} SDBM{"" if args.sdbms == 1 else "s"}, scenario '
        f'{args.scenario}, '
        f'{"sim time" if args.sim_time else "wall time"}; logs in {run_dir}'
    )
    graph = None
    try:
        if others == 0:
            # nobody on this domain here: no namespace can be live, so the nodes start at once
            # and the launcher's own node (rclpy's start-up, 0.3-0.4 s) comes up while they
            # import (issue #19: the first tick within a second)
            say(first_line)
            _start(cmds, procs, run_dir, env)
            graph = _Graph(args)
        else:
            graph = _Graph(args)
            live = graph.live_namespaces(
                [f'/sdbm{i}' for i in range(1, args.sdbms + 1)] + ['/', '/vehicle'],
                wait=3.5, participants=others,
            )
            if live:
                raise ConfigError(
                    f'namespace(s) {", ".join(sorted(live))} already live on ROS_DOMAIN_ID='
                    f'{os.environ.get("ROS_DOMAIN_ID", "0")} (nodes: '
                    f'{", ".join(sorted(live.values()))}); '
                    'stop that run or use another ROS_DOMAIN_ID'
                )
            say(first_line)
            _start(cmds, procs, run_dir, env)
        rc = _supervise(args, procs, stop, say, graph, ending)
    finally:
        # the nodes' final reports (nodes/base.final_report) reach the summary while the DDS
        # thread still spins: it stops after the nodes
        rc = max(rc, _shutdown(procs, say, before_recorder=ending.get('nodes_stopped')))
        if ending.get('spin_stop'):
            ending['spin_stop']()
        if graph is not None:
            graph.close()
        for s, h in old.items():
            signal.signal(s, h)
    if ending.get('summary') and not args.quiet:
        for line in ending['summary']():
            print(line, flush=True)
    if rc == 0 and stop['why'] in ('interrupted', 'terminated'):
        return 130 if stop['why'] == 'interrupted' else 143
    if rc:
        for p in procs:
            if p.popen.returncode not in (0, None):
                tail = p.log.read_text().strip().splitlines()[-5:]
                print(
                    f'sdbm launch: {p.name} exited with {p.popen.returncode}:\n  '
                    + '\n  '.join(tail),
                    file=sys.stderr,
                )
    return rc


def _start(cmds, procs: list, run_dir: Path, env: dict) -> None:
    """Start the graph's processes (appended to ``procs`` as they start)."""
    for label, argv in cmds:
        log = run_dir / (label.strip('/').replace('/', '_') + '.log')
        fh = open(log, 'w')
        # own process group: Ctrl-C in the terminal reaches the launcher only, which stops the
        # rest in order; and a parent-death signal: the children die with the launcher, even on
        # SIGKILL
        procs.append(
            Proc(
                label,
                subprocess.Popen(
                    argv,
                    stdout=fh,
                    stderr=subprocess.STDOUT,
                    env=env,
                    start_new_session=True,
                    preexec_fn=_die_with_parent,
                ),
                log,
            )
        )


#: RTPS well-known ports (DDSI-RTPS 2.x, 9.6.1.1): PB + DG domain + d1 + PG participant
_PB, _DG, _PG, _D1 = 7400, 250, 2, 10
#: the most participants one host's port range holds per domain ((DG - d1) / PG)
_MAX_PARTICIPANTS = 120


def domain_is_empty_here(domain: int) -> bool:
    """Return True if no DDS participant of ``domain`` runs on this machine (see below)."""
    return participants_here(domain) == 0


def participants_here(domain: int) -> int | None:
    """
    Return how many DDS participants of ``domain`` run on this machine (None: cannot tell).

    Every RTPS participant binds the metatraffic and the user unicast port of its participant
    index, PB + DG domain + d1 + PG index (7410 + 250 domain + 2 index) and the one above,
    taking the lowest free index; an index whose two ports do not bind here is a participant.
    With none the launcher need not wait for discovery at all; with some it waits until it
    has discovered each (its endpoints) instead of a whole periodic announcement (Fast DDS
    finds a participant beyond the first few only then, every 3 s).

    What it cannot see: participants on other hosts (only with
    ROS_AUTOMATIC_DISCOVERY_RANGE other than LOCALHOST: then this returns None and the
    launcher waits the whole time), a DDS configured with other port parameters, and a second
    launch started in the same instant.
    """
    import socket

    if os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST') != 'LOCALHOST':
        return None
    base = _PB + _DG * domain + _D1
    if domain < 0 or base + _PG * _MAX_PARTICIPANTS > 65535:
        return None  # no well-known ports for this domain: wait as before

    def taken(port):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sk:
            try:
                sk.bind(('0.0.0.0', port))
            except OSError:
                return True
        return False

    # both of the index's ports, metatraffic and user unicast (PB + DG domain + d3 + PG
    # index, one above): a socket of any program may hold one of them by chance where the
    # domain's ports lie in the kernel's ephemeral range (domains 101-214 on Linux; every
    # Fast DDS participant holds such a port), two adjacent ones hardly
    return sum(1 for i in range(_MAX_PARTICIPANTS)
               if taken(base + _PG * i) and taken(base + _PG * i + 1))


def participants_seen(node, own: tuple[str, ...]) -> int:
    """
    Return how many participants ``node`` has discovered with their endpoints.

    A participant is the GUID prefix (the first 12 bytes) of its endpoints' GIDs; one
    without any publisher or subscription, or whose nodes are not known yet, is not counted
    (a wait on it then runs on, at most its time); endpoints of the nodes named ``own`` (the
    caller's) are left out.
    """
    prefixes = set()
    for topic, _ in node.get_topic_names_and_types():
        for info in (node.get_publishers_info_by_topic(topic)
                     + node.get_subscriptions_info_by_topic(topic)):
            # an endpoint whose node is not known yet (its participant's node list, on
            # ros_discovery_info, still on its way) does not count: the nodes must be known
            if info.node_name not in own + ('_NODE_NAME_UNKNOWN_',):
                prefixes.add(bytes(info.endpoint_gid[:12]))
    return len(prefixes)


class _Graph:
    """
    The launcher's own rclpy node.

    Sees what is live on the domain, the drivers' status, /diagnostics.
    """

    def __init__(self, args):
        import rclpy
        from rclpy.node import Node
        from rclpy.signals import SignalHandlerOptions

        # keep the launcher's own SIGINT/SIGTERM handling: it must stop the nodes in order
        use_package_dds_profile()
        self.ctx = rclpy.Context()
        rclpy.init(
            args=['--ros-args', '--disable-rosout-logs'],
            context=self.ctx,
            signal_handler_options=SignalHandlerOptions.NO,
        )
        self.node = Node(
            'sdbm_launch', context=self.ctx, enable_rosout=False, start_parameter_services=False
        )
        self.t0 = time.monotonic()

    def spin(self, timeout: float) -> None:
        import rclpy

        ex = getattr(self, '_ex', None)
        if ex is None:
            ex = self._ex = rclpy.executors.SingleThreadedExecutor(context=self.ctx)
            ex.add_node(self.node)
        ex.spin_once(timeout_sec=timeout)

    def live_namespaces(self, namespaces, wait: float = 3.5,
                        participants: int | None = None) -> dict[str, str]:
        """
        Return the namespaces of ``namespaces`` that have nodes on this domain already.

        After a discovery wait of at most ``wait`` s.  Fast DDS with localhost discovery finds a
        participant beyond the first few only at its periodic announcement (every 3 s,
        measured), hence the wait; it ends early on a find, and once it has discovered
        ``participants`` others (those on this machine before the launcher's own,
        :func:`participants_here`) with their endpoints: their nodes are then known.
        """
        end = time.monotonic() + wait
        found: dict[str, str] = {}
        self.why = 'waited'  # why the wait ended (the tests read it)
        while time.monotonic() < end:
            self.spin(0.05)
            for name, ns in self.node.get_node_names_and_namespaces():
                if name == 'sdbm_launch':
                    continue
                if ns in namespaces and (ns != '/' or name in ('recorder',)):
                    found[ns] = f'{ns.rstrip("/")}/{name}'
            if found:
                self.why = 'found'
                break
            if participants is not None and self.participants_seen() >= participants:
                self.why = 'every participant here discovered'
                break
        else:
            self.why = 'waited'
        return found

    def participants_seen(self) -> int:
        """Return how many other participants this node has discovered with their endpoints."""
        return participants_seen(self.node, ('sdbm_launch',))

    def close(self) -> None:
        try:
            self.node.destroy_node()
        finally:
            self.ctx.try_shutdown()


#: a node whose /diagnostics stay away this long is taken as hung [s]
LIVENESS_TIMEOUT = 6.0
#: every node must have reported on /diagnostics this long after the start [s]
STARTUP_TIMEOUT = 25.0
#: at the end, how long the launcher waits for the nodes' final reports [s] (they come as
#: the nodes stop, before the recorder is stopped)
FINAL_REPORT_WAIT = 1.0

#: simulated time: a running scenario whose clock has not moved this long (wall s, at least 20
#: ticks at the real-time factor) while every node reports has stalled: a lost sample the
#: lockstep waits for (each node re-sends its last samples after 0.3 s; this is the last resort)
STALL_TIMEOUT = 15.0


def _supervise(args, procs: list[Proc], stop: dict, say, graph: _Graph, ending: dict) -> int:
    """
    Watch the drivers' status, the nodes' /diagnostics and the processes.

    Return 1 if one died or hung.  ``ending`` gets what the launcher calls after it: the
    DDS thread's stop (``spin_stop``: it goes on through the shutdown, for the nodes' final
    reports), a wait for those reports (``nodes_stopped``) and the summary (``summary``).
    """
    from diagnostic_msgs.msg import DiagnosticArray
    from std_msgs.msg import String

    from ..nodes.base import DIAG_QOS, STATE_QOS

    node = graph.node
    status: dict[int, str] = {}
    seen: dict[str, float] = {}  # node -> last /diagnostics (monotonic)
    info: dict[str, dict] = {}
    for i in range(1, args.sdbms + 1):
        node.create_subscription(
            String,
            f'/sdbm{i}/driver/status',
            lambda m, i=i: status.__setitem__(i, m.data),
            STATE_QOS,
        )

    def on_diag(msg):
        now = time.monotonic()
        for st in msg.status:
            who = st.name.split(':')[0]
            if who.startswith(('/sdbm', '/vehicle/')):
                seen[who] = now
                faults = info.get(who, {}).get('_faults', [])
                level = (
                    int.from_bytes(st.level, 'little')
                    if isinstance(st.level, bytes)
                    else int(st.level)
                )
                if level > 0 and st.message not in faults:
                    faults = faults + [st.message]
                info[who] = {kv.key: kv.value for kv in st.values}
                info[who]['_message'] = st.message
                info[who]['_faults'] = faults
                info[who]['_rx'] = now  # when the report came: the real-time factor's wall clock

    # every node's final report comes at once at the end (22 of a vehicle's process): a history
    # deep enough for the burst (DIAG_QOS keeps 10)
    from rclpy.qos import QoSProfile

    deep = QoSProfile(history=DIAG_QOS.history, depth=256, reliability=DIAG_QOS.reliability,
                      durability=DIAG_QOS.durability)
    node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, deep)
    # DDS is served from a thread of its own: the supervision below must go on even if a DDS call
    # blocks
    # (a child stopped while it holds a shared-memory lock of the transport can stall its peers)
    import threading

    spinning = {'on': True}

    def spin():
        said = False
        while spinning['on']:
            try:
                graph.spin(0.05)
            except Exception as exc:  # noqa: BLE001 - one bad callback must not deafen it
                if not graph.ctx.ok():
                    return  # the context is shutting down
                # it goes on (it used to end here, silently: a summary of a run that ran then
                # said "never started", seen once in CI); said once, the rest are counted
                stop['graph_errors'] = stop.get('graph_errors', 0) + 1
                if not said:
                    said = True
                    say("sdbm launch: the launcher's graph thread: "
                        f'{type(exc).__name__}: '
                        f'{exc} (it goes on)')
                time.sleep(0.05)

    th = threading.Thread(target=spin, daemon=True)
    th.start()
    board = _Board(args.sdbms, quiet=args.quiet)

    def spin_stop():
        spinning['on'] = False
        th.join(timeout=1.0)

    def nodes_stopped():
        # the final reports of every node that reported before (they come as the nodes stop;
        # the recorder is stopped after this, so the bag has them too)
        deadline = time.monotonic() + FINAL_REPORT_WAIT
        while time.monotonic() < deadline and any(
            'final' not in info.get(who, {}) for who in list(seen)
        ):
            time.sleep(0.02)

    ending.update(
        spin_stop=spin_stop, nodes_stopped=nodes_stopped,
        summary=lambda: _summary(args, status, info, board, stop.get('why')) + (
            [f'  the launcher may have missed reports: {stop["graph_errors"]} errors in its '
             'graph thread (the bag has what the nodes sent)'] if stop.get('graph_errors')
            else []),
    )
    try:
        return _watch(args, procs, stop, say, status, seen, info, board)
    except Exception as exc:  # noqa: BLE001 - say it, then the graph is stopped in order
        say(
            f'sdbm launch: the supervision failed ({type(exc).__name__}: {exc}); stopping the '
            'graph'
        )
        return 1
    finally:
        board.close()


def _num(d: dict, key: str) -> float | None:
    try:
        return float(d[key])
    except (KeyError, TypeError, ValueError):
        return None


class _Board:
    """
    Per-SDBM progress: redrawn in place every second on a terminal.

    Plain lines every 5 s otherwise.
    """

    def __init__(self, n: int, quiet: bool):
        self.n, self.quiet = n, quiet
        self.tty = sys.stdout.isatty() and os.environ.get('TERM', '') != 'dumb'
        self.drawn = 0
        self.last = 0.0
        self.first: dict[
            int, tuple[float, float]
        ] = {}  # SDBM -> (wall, simulated t) of the first report

    def rtf(self, i: int, t_sim: float | None, now: float) -> float | None:
        if t_sim is None:
            return None
        w0, t0 = self.first.setdefault(i, (now, t_sim))
        return (t_sim - t0) / (now - w0) if now - w0 > 2.0 else None

    def line(self, i: int, st: str, info: dict, now: float) -> str:
        d, pl, c = (info.get(f'/sdbm{i}/{n}', {}) for n in ('driver', 'plant', 'controller'))
        pl = pl or info.get('/vehicle/vehicle', {})  # a whole vehicle: its simulator
        t_sc, v, t_sim = _num(d, 'scenario_t'), _num(pl, 'v'), _num(pl, 't')
        # the plant's clock against the wall clock of the same report's arrival (not of this
        # line: reports come once a second, which would move the figure by up to 1/5)
        rtf = self.rtf(i, t_sim, pl.get('_rx', now))
        late = int((_num(pl, 'late_ticks') or 0) + (_num(pl, 'missed_ticks') or 0))
        faults = sorted(
            {
                f
                for who, x in list(info.items())  # a copy: the DDS thread adds nodes
                if who.startswith(f'/sdbm{i}/')
                for f in x.get('_faults', [])
            }
        )
        return (
            f'/sdbm{i} {st:<9} t {"-" if t_sc is None else f"{t_sc:7.2f}"} s  '
            f'v {"-" if v is None else f"{v:6.2f}"} m/s  mode {c.get("mode") or "-":<16} '
            f'{"" if rtf is None else f"x{rtf:.1f} real time  "}late+missed ticks {late}'
            + (f'  FAULTS {len(faults)}' if faults else '')
        )

    def update(self, status: dict, info: dict, say) -> None:
        now = time.monotonic()
        if self.quiet or now - self.last < (1.0 if self.tty else 5.0):
            return
        self.last = now
        lines = [self.line(i, status.get(i, 'starting'), info, now) for i in range(1, self.n + 1)]
        if self.tty:  # move up over the previous board and redraw it
            sys.stdout.write(
                ('\033[F\033[K' * self.drawn) + '\n'.join('  ' + ln for ln in lines) + '\n'
            )
            sys.stdout.flush()
            self.drawn = len(lines)
        else:
            for ln in lines:
                say('sdbm launch: ' + ln)

    def forget(self) -> None:
        """Something else was printed: the next board starts below it."""
        self.drawn = 0

    def close(self) -> None:
        self.drawn = 0


def _summary(args, status: dict, info: dict, board: _Board, why: str | None) -> list[str]:
    """
    One screen at the end, from the nodes' final reports (the counts the bag holds).

    Per SDBM where its scenario got to, its timing and the faults seen.
    """
    out = ['sdbm launch: summary']
    for i in range(1, args.sdbms + 1):
        pl = info.get(f'/sdbm{i}/plant') or info.get('/vehicle/vehicle', {})
        c = info.get(f'/sdbm{i}/controller', {})
        d = info.get(f'/sdbm{i}/driver', {})
        t_sc = _num(d, 'scenario_t')
        ticks = _num(pl, 'ticks')
        p99 = _num(pl, 'latency_p99_us')
        st = status.get(i)
        if st is None:
            # no status from its driver: whether it ran is not the launcher's to say (a run the
            # launcher did not hear can still be in the bag: CI, loaded, 2026-12-21)
            heard = 'reports heard, no status' if (pl or c or d) else 'the launcher heard nothing'
            st = f'{heard} from it' + (' (the bag has what was recorded)' if args.record else '')
        t_txt = '-' if t_sc is None else f'{t_sc:.2f}'
        if st in ('running', 'waiting', 'interrupted'):
            # stopped before its end: by the user, --duration, or a failure
            how = {'duration': 'stopped by --duration', 'interrupted': 'interrupted',
                   'terminated': 'terminated'}.get(why, 'stopped')
            st = f'{how} at scenario t = {t_txt} s'
        else:
            st = f'{st}, scenario t = {t_txt} s'
        stale = [n for n in (pl, c, d) if n and 'final' not in n]
        out.append(
            f'  /sdbm{i}: {st}, v = {pl.get("v", "-")} m/s, mode changes '
            f'{c.get("mode_changes", "-")}'
            + (' (a node sent no final report: its last periodic one)' if stale else '')
        )
        out.append(
            f'    plant ticks {"-" if ticks is None else int(ticks)}, late '
            f'{pl.get("late_ticks", "-")}, '
            f'missed {pl.get("missed_ticks", "-")}'
            + ('' if p99 is None or p99 != p99 else f', loop latency p99 {p99:.0f} us')
        )
        faults = [
            (who.rsplit('/', 1)[1], f)
            for who, x in sorted(info.items())
            if who.startswith(f'/sdbm{i}/')
            for f in x.get('_faults', [])
        ]
        for who, f in faults[:6]:
            out.append(f'    fault seen at {who}: {f}')
        if len(faults) > 6:
            out.append(
                f"    ... {len(faults) - 6} more faults (the bag's /diagnostics has them all)"
            )
    if args.record:
        out.append(
            f'  bag: {args.record} (sdbm bag check {args.record}; sdbm bag plot {args.record})'
        )
    return out


def _watch(args, procs, stop, say, status, seen, info, board) -> int:
    """
    Run the launcher's main loop.

    Processes, liveness (last /diagnostics), progress, the end of the run.
    """
    plain = say

    def say(*a):  # a line of its own: the progress board is redrawn below it
        plain(*a)
        board.forget()

    t_start = time.monotonic()
    expected = expected_nodes(args)  # every node reports
    announced = set()
    clocks: dict[str, tuple[float, float]] = {}  # clock owner -> (simulated t, wall when it moved)
    rtf = getattr(args, 'real_time_factor', 1.0) or 0.0
    stall_after = max(STALL_TIMEOUT, 20 * 0.005 / rtf) if rtf > 0 else STALL_TIMEOUT
    while stop['why'] is None:
        time.sleep(0.05)
        now = time.monotonic()
        for p in procs:
            if p.popen.poll() is not None:
                say(
                    f'sdbm launch: {p.name} died (exit code {p.popen.returncode}); stopping the '
                    'graph'
                )
                return 1
        for who, t in list(seen.items()):
            if now - t > LIVENESS_TIMEOUT:
                say(
                    f'sdbm launch: {who} stopped reporting (no /diagnostics for {now - t:.0f} s: '
                    'hung?); '
                    'stopping the graph'
                )
                return 1
        if now - t_start > STARTUP_TIMEOUT:
            silent = sorted(expected - set(seen))
            if silent:
                say(
                    f'sdbm launch: {", ".join(silent)} stopped reporting (no /diagnostics in the '
                    f'{STARTUP_TIMEOUT:.0f} s since the start: hung at start-up?); stopping the '
                    'graph'
                )
                return 1
        if args.sim_time:
            stalled = _stalled_clock(args, status, info, clocks, now, stall_after)
            if stalled:
                say(stalled)
                return 1
        # copies (one C-level call each): the DDS thread adds entries while this loop runs, and a
        # dict that changes size under a Python loop raises (seen under load at start-up)
        for i, st in list(status.items()):
            if st != 'waiting' and i not in announced:
                announced.add(i)
                say(f'sdbm launch: /sdbm{i} connected, scenario running')
        board.update(status, info, say)
        states = list(status.values())
        if len(states) == args.sdbms and all(s == 'finished' for s in states):
            say('sdbm launch: every scenario finished')
            stop['why'] = 'finished'
        elif args.duration is not None and now - t_start >= args.duration:
            say(f'sdbm launch: --duration {args.duration:g} s reached')
            stop['why'] = 'duration'
    return 0


def _stalled_clock(args, status, info, clocks, now, stall_after) -> str | None:
    """Return the line naming a running SDBM whose simulated clock stopped, else None."""
    for i, st in list(status.items()):
        if st != 'running':
            continue
        who = '/vehicle/vehicle' if getattr(args, 'vehicle', False) else f'/sdbm{i}/plant'
        t = _num(info.get(who, {}), 't')
        if t is None:
            continue
        last = clocks.get(who)
        if last is None or t != last[0]:
            clocks[who] = (t, now)
        elif now - last[1] > stall_after:
            return (
                f'sdbm launch: the simulated clock of /sdbm{i} stopped at t = {t:.3f} s for '
                f'{now - last[1]:.0f} s while its nodes report (a sample the lockstep waits for '
                'was lost: see the logs); stopping the graph'
            )
    return None


def _shutdown(procs: list[Proc], say, timeout: float = 4.0, before_recorder=None) -> int:
    """
    SIGINT everything (recorder last, so it sees the final samples and reports), wait, escalate.

    ``before_recorder`` is called between the nodes and the recorder.
    """
    rc = 0
    groups = (
        [p for p in procs if p.name != 'recorder'],
        [p for p in procs if p.name == 'recorder'],
    )
    for gi, group in enumerate(groups):
        if gi == 1 and before_recorder is not None:
            before_recorder()
        for p in group:
            if p.popen.poll() is None:
                p.popen.send_signal(signal.SIGINT)
                p.popen.send_signal(
                    signal.SIGCONT
                )  # a stopped (SIGSTOP) child must get to its handler too
        deadline = time.monotonic() + timeout
        for p in group:
            try:
                p.popen.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                say(f'sdbm launch: {p.name} did not stop on SIGINT; killing it')
                p.popen.kill()
                p.popen.wait()
                rc = 1
            if p.popen.returncode == -signal.SIGALRM:
                # the node's own shutdown watchdog (nodes/base.py): its outputs were flushed and
                # its bag closed before the middleware's clean-up that did not return
                say(
                    f'sdbm launch: warning: {p.name}: the DDS clean-up did not return; the '
                    f"node's shutdown watchdog ended it after {SHUTDOWN_GRACE_S} s"
                )
            elif p.popen.returncode not in (0, -signal.SIGINT, 130):
                rc = 1
    return rc
