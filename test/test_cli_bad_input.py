"""
Every bad file and option.

One line naming the file, field or option, exit 2, no traceback (issue #12, 9).
"""

from pathlib import Path
import subprocess
import time

from graph_helpers import BIN, env_for
import pytest
from sdbm_ros.core.config import load_yaml, MAX_YAML_BYTES

REPO = Path(__file__).resolve().parents[1]


def _run(sdbm_cmd, *args, timeout=60):
    return subprocess.run([sdbm_cmd, *args], capture_output=True, text=True, timeout=timeout)


def _one_line_exit_2(r, *needles):
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    err = r.stderr.strip()
    assert 'Traceback' not in err and len(err.splitlines()) == 1, err
    for n in needles:
        assert n in err, (n, err)


def test_an_integer_where_a_float_goes_is_that_float_and_checked_before_anything_starts(
    tmp_path, sdbm_cmd
):
    """`T_max: 2000000` means 2000000.0 (as `sdbm param set` takes it): out of range."""
    from sdbm_ros.core.param_specs import node_values

    assert node_values('brake', {'T_max': 9000}, where='f')['T_max'] == 9000.0
    assert isinstance(node_values('brake', {'T_max': 9000}, where='f')['T_max'], float)
    p = tmp_path / 'p.yaml'
    p.write_text('/**/brake:\n  ros__parameters:\n    T_max: 2000000\n')
    t0 = time.monotonic()
    r = _run(sdbm_cmd, 'launch', '--params', str(p))
    _one_line_exit_2(r, 'T_max', '2000000.0', 'outside', str(p))
    assert time.monotonic() - t0 < 20


@pytest.mark.parametrize('how', ['p', 'file'])
def test_a_node_started_by_hand_takes_an_integer_for_a_float(tmp_path, domain_id, how):
    """`-p s_ref:=5` is 5.0 to the node (rclpy alone refuses its type): here out of range."""
    if how == 'file':
        f = tmp_path / 'int.yaml'
        f.write_text('/**/controller:\n  ros__parameters:\n    s_ref: 5\n')
        args = ['--params-file', str(f)]
    else:
        args = ['-p', 's_ref:=5']
    r = subprocess.run(
        [str(BIN / 'controller'), '--ros-args', '-r', '__ns:=/sdbm1', *args],
        capture_output=True, text=True, timeout=60, env=env_for(domain_id, tmp_path),
    )
    assert r.returncode == 2, (r.returncode, r.stderr[-2000:])
    err = r.stderr.strip()
    assert 'Traceback' not in err and len(err.splitlines()) == 1, err
    assert 'INTEGER' not in err and 'value: 5.0' in err and 's_ref' in err, err


def test_bad_scenario_files(tmp_path, sdbm_cmd):
    bad = tmp_path / 'latin1.yaml'
    bad.write_bytes('name: b\xe4d\n'.encode('latin-1'))
    _one_line_exit_2(_run(sdbm_cmd, 'launch', '--scenario', str(bad)), str(bad), 'UTF-8')
    bomb = tmp_path / 'bomb.yaml'
    bomb.write_text(
        'a: &a ["x","x","x","x","x","x","x","x","x"]\nb: &b [*a,*a,*a,*a,*a,*a,*a,*a,*a]\n'
        'c: &c [*b,*b,*b,*b,*b,*b,*b,*b,*b]\nname: [*c,*c,*c,*c,*c,*c,*c,*c,*c]\n'
    )
    t0 = time.monotonic()
    _one_line_exit_2(_run(sdbm_cmd, 'launch', '--scenario', str(bomb)), str(bomb), 'aliases')
    assert time.monotonic() - t0 < 20
    big = tmp_path / 'big.yaml'
    big.write_text('name: big\n# ' + 'x' * (MAX_YAML_BYTES + 10) + '\n')
    _one_line_exit_2(_run(sdbm_cmd, 'launch', '--scenario', str(big)), str(big), 'larger')


def test_bad_launch_options(tmp_path, sdbm_cmd):
    f = tmp_path / 'afile'
    f.write_text('x')
    _one_line_exit_2(_run(sdbm_cmd, 'launch', '--record', str(f)), '--record', 'file')
    _one_line_exit_2(_run(sdbm_cmd, 'launch', '--real-time-factor', 'nan'), '--real-time-factor')
    _one_line_exit_2(_run(sdbm_cmd, 'launch', '--duration', '-1'), '--duration')
    _one_line_exit_2(_run(sdbm_cmd, 'launch', '--duration', 'inf'), '--duration')


def test_a_folder_named_like_a_scenario_does_not_shadow_it(tmp_path, sdbm_cmd):
    import os

    from sdbm_ros.core.scenario import load_scenario

    (tmp_path / 'fig6').mkdir()
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        assert load_scenario('fig6').name == 'fig6'
    finally:
        os.chdir(cwd)


@pytest.mark.parametrize('text', ['-1.0e12', '-1.0e+12', '-1e12'])
def test_yaml_floats_mean_what_rcl_reads(tmp_path, text):
    f = tmp_path / 'x.yaml'
    f.write_text(f'K_R: {text}\n')
    assert load_yaml(f) == {'K_R': -1.0e12}
    f.write_text('n: 3\n')
    assert load_yaml(f) == {'n': 3} and isinstance(
        load_yaml(f)['n'], int
    )  # an integer stays one (as in rcl)


@pytest.mark.parametrize(
    'exe', ['plant', 'controller', 'brake', 'vehicle', 'estimator', 'sdbm_graph', 'vehicle_graph']
)
def test_node_executables_answer_help_without_starting(exe):
    from pathlib import Path
    import sys

    r = subprocess.run(
        [str(Path(sys.executable).parent / exe), '--help'],
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert r.returncode == 0 and r.stdout.startswith(f'usage: {exe}') and 'rate_hz' in r.stdout
    if exe.endswith('_graph'):  # a composed process says how to turn the in-process path off
        assert '--no-intra-process' in r.stdout.splitlines()[0]


@pytest.mark.parametrize(
    'exe,how',
    [
        ('controller', ['-p', 'wsp.KR:=20000.0']),
        ('controller', 'file'),
        ('plant', ['-p', 'creep.mu:=0.3']),
        ('recorder', ['-p', 'output:=BAG', '-p', 'outptu:=BAG']),
        ('sdbm_graph', 'file'),
        ('sdbm_graph', ['-p', 's_rf:=0.25']),
    ],
)
def test_a_node_started_by_hand_refuses_a_parameter_it_lacks(tmp_path, domain_id, exe, how):
    """`ros2 run sdbm_ros controller --ros-args -p wsp.KR:=...`: a typo, said at once (exit 2)."""
    if how == 'file':
        f = tmp_path / 'typo.yaml'
        f.write_text('/**/controller:\n  ros__parameters:\n    wsp.KR: 20000.0\n')
        how = ['--params-file', str(f)]
    how = [a.replace('BAG', str(tmp_path / 'bag')) for a in how]
    env = env_for(domain_id, tmp_path)
    t0 = time.monotonic()
    r = subprocess.run(
        [str(BIN / exe), '--ros-args', '-r', '__ns:=/sdbm1', *how],
        capture_output=True,
        text=True,
        timeout=60,
        env=env,
    )
    assert r.returncode == 2, (r.returncode, r.stderr[-2000:])
    err = r.stderr.strip()
    assert 'Traceback' not in err and len(err.splitlines()) == 1, err
    assert 'no parameter' in err and 'did you mean' in err, err
    assert time.monotonic() - t0 < 30
    assert not (tmp_path / 'bag').exists()  # the recorder opened nothing


def test_a_global_parameter_one_node_of_a_composed_process_has_is_no_typo(tmp_path, domain_id):
    """`-p` reaches every node of `sdbm_graph`; only the controller has s_ref: it runs."""
    env = env_for(domain_id, tmp_path)
    p = subprocess.Popen(
        [str(BIN / 'sdbm_graph'), '--ros-args', '-r', '__ns:=/sdbm1',
         '-p', 's_ref:=0.25'],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
    )
    try:
        with pytest.raises(subprocess.TimeoutExpired):
            p.wait(timeout=6)
    finally:
        p.send_signal(2)
        _, err = p.communicate(timeout=30)
    assert p.returncode == 0 and 'no parameter' not in err, err[-2000:]


def test_sdbm_version(sdbm_cmd):
    r = subprocess.run([sdbm_cmd, '--version'], capture_output=True, text=True, timeout=30)
    assert r.returncode == 0 and r.stdout.startswith('sdbm_ros ')


@pytest.mark.parametrize(
    'args,what',
    [
        (['analyze', 'creep-curve', '--s-max', '-1'], 'argument --s-max: must be a finite number'),
        (['analyze', 'creep-curve', '--s-max', 'inf'], '--s-max: must be a finite number > 0'),
        (['analyze', 'creep-curve', '--speed', 'nan'], '--speed: must be a finite number >='),
        (['analyze', 'creep-curve', '--speed', '-5'], "m/s and <= 200 m/s, got '-5'"),
        (['analyze', 'phase-portrait', '--brake', '-5'], '--brake: must be a finite number > 0 N'),
        (['analyze', 'phase-portrait', '--brake', 'inf'], "> 0 N m and <= 1e+07 N m, got 'inf'"),
        (['analyze', 'phase-portrait', '--drive', '1e9'], '<= 1e+07 N m, got'),
        (['analyze', 'phase-portrait', '--v0', 'inf'], '--v0: must be a finite number > 0 m/s'),
        (['analyze', 'phase-portrait', '--v-max', 'nan'], '--v-max: must be a finite number'),
        (['analyze', 'phase-portrait', '--dt', '0'], '--dt: must be a finite number > 0 s'),
        (['analyze', 'phase-portrait', '--dt', '1e-9'], '--horizon / --dt is 2e+11 samples'),
        (['analyze', 'poles', '--speeds', '1'], '--speeds: must be an integer >= 2'),
        (['param', 'get', '/sdbm1/controller', 's_ref', '--timeout', 'nan'], '--timeout: must be'),
        (['param', 'get', '/sdbm1/controller'], 'required: NAME'),
        (['bag', 'plot', '/nonexistent', '--sdbm', '0'], '--sdbm: must be an integer >= 1'),
        (['bag', 'plot', '/nonexistent', '--s-ref', 'nan'], '--s-ref: must be a finite number'),
        (['launch', '--sdbms', 'two'], "--sdbms: invalid int value: 'two'"),
        (
            ['analyze', 'phase-portrait', '--set', str(REPO / 'config' / 'creep_sets.yaml')],
            '--set must name one creep set',
        ),
    ],
)
def test_bad_options_exit_2_with_one_line(sdbm_cmd, args, what, tmp_path):
    """A number that is not finite or out of range, refused by the parser (see --help)."""
    out = ['-o', str(tmp_path / 'x.png')] if args[0] == 'analyze' else []
    r = subprocess.run(
        [sdbm_cmd, *args, *out],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert (
        what in r.stderr
        and 'Traceback' not in r.stderr
        and len(r.stderr.strip().splitlines()) == 1
    )


def test_output_into_a_closed_pipe_ends_quietly(sdbm_cmd):
    """`sdbm ... --json | head`: no BrokenPipeError traceback."""
    speeds = ' '.join(
        f'--speed {1 + i * 0.1:.1f}' for i in range(200)
    )  # ~100 KiB of JSON: more than a pipe holds
    r = subprocess.run(
        f"'{sdbm_cmd}' analyze creep-curve --json -o /dev/null {speeds} | head -1",
        shell=True,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert (
        r.stdout.strip() == '{' and 'Traceback' not in r.stderr and 'BrokenPipe' not in r.stderr
    ), r.stderr


def test_a_mistyped_scenario_gets_a_did_you_mean_and_sdbm_scenarios_lists_them(sdbm_cmd):
    """Issue #20: --scenario fig66 names fig6; `sdbm scenarios` lists every shipped file."""
    _one_line_exit_2(_run(sdbm_cmd, 'launch', '--scenario', 'fig66'), "did you mean 'fig6'?")
    r = _run(sdbm_cmd, 'scenarios')
    assert r.returncode == 0, r.stderr
    for f in sorted((REPO / 'config' / 'scenarios').glob('*.yaml')) + sorted(
        (REPO / 'config' / 'tracks').glob('*.yaml')
    ):
        line = next(ln for ln in r.stdout.splitlines() if ln.split()[:1] == [f.stem])
        assert len(line.split()) > 3, line  # with its description
    assert 'Fig. 6: 4000 N m driving' in r.stdout  # a sentence, not cut at "Fig."


def test_every_help_page_names_its_exit_codes():
    """Issue #20: `--help` of every command and subcommand says what its exit codes mean."""
    import argparse

    from sdbm_ros.tools.cli import build_parser

    pages = []

    def walk(p, path):
        pages.append((path, p.format_help()))
        for a in p._actions:
            if isinstance(a, argparse._SubParsersAction):
                for name, sp in a.choices.items():
                    walk(sp, f'{path} {name}')

    walk(build_parser(), 'sdbm')
    assert len(pages) > 15
    missing = [
        path for path, text in pages if 'exit code' not in ' '.join(text.lower().split())
    ]
    assert not missing, missing
    bag_check = dict(pages)['sdbm bag check']
    assert '1 a criterion failed' in ' '.join(bag_check.split())


def test_param_on_an_empty_domain_says_at_once_that_the_node_is_not_there(
    tmp_path, domain_id
):
    """
    `sdbm param` on a domain where nothing runs: exit 2 and the node named, without its wait.

    0.12.0 waited for the whole --timeout (30 s here); with no other participant bound on this
    machine it now answers at once.
    """
    env = env_for(domain_id, tmp_path)
    t0 = time.monotonic()
    r = subprocess.run(
        [str(BIN / 'sdbm'), 'param', 'get', '/sdbm9/controller', 's_ref', '--timeout', '30'],
        capture_output=True, text=True, timeout=60, env=env,
    )
    took = time.monotonic() - t0
    assert r.returncode == 2 and r.stderr == (
        'sdbm param: node /sdbm9/controller is not on the graph\n'), r.stderr
    assert took < 20.0, took  # not the --timeout


def test_param_keeps_looking_while_a_participant_here_has_not_shown_itself(tmp_path, domain_id):
    """
    A participant bound on this machine but not yet discovered keeps `sdbm param` looking.

    Beside a busy loop a graph's participant was discovered only after the graph had been quiet
    for 4.5 s, and a call on a node that ran was answered "not on the graph" (CI, 2026-12-21).
    Here a node with endpoints is on the graph (the observer) and, in a second phase, a pair of
    ports of the domain's next participant index is held the way a participant holds them:
    while that one has not shown its endpoints, the call runs on to its --timeout.
    """
    import socket

    from graph_helpers import Observer
    from sdbm_ros.tools.launch import _D1, _DG, _PB, _PG

    env = env_for(domain_id, tmp_path)

    def ask():
        t0 = time.monotonic()
        r = subprocess.run(
            [str(BIN / 'sdbm'), 'param', 'get', '/sdbm1/controller', 's_ref', '--timeout', '9'],
            capture_output=True, text=True, timeout=60, env=env,
        )
        return r, time.monotonic() - t0

    obs = Observer(['/sdbm2'], domain_id)
    held = []
    try:
        # every participant here discovered: the graph is complete after its 4.5 s of quiet
        r, took = ask()
        assert r.returncode == 2 and r.stderr.startswith(
            'sdbm param: node /sdbm1/controller is not on the graph'), r.stderr
        assert took < 8.5, took
        # one more bound here, never announced: not complete, the whole --timeout
        base = _PB + _DG * domain_id + _D1
        for i in range(1, 20):
            pair = []
            try:
                for port in (base + _PG * i, base + _PG * i + 1):
                    sk = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                    pair.append(sk)
                    sk.bind(('0.0.0.0', port))
            except OSError:
                for sk in pair:
                    sk.close()
                continue
            held = pair
            break
        assert held, 'no free participant index'
        r, took = ask()
        assert r.returncode == 2 and r.stderr.startswith(
            'sdbm param: node /sdbm1/controller not found within 9 s'), r.stderr
        assert took >= 9.0, took
    finally:
        for sk in held:
            sk.close()
        obs.close()


def test_param_calls_at_once_count_each_other_and_answer_before_the_quiet_cap(
    tmp_path, domain_id
):
    """
    Four `sdbm param` calls at once on a node that is not there: each answers on the count.

    The calls have no endpoints, so each counted only itself among the participants bound here:
    beside the others the count never matched, and every call waited for ``QUIET_CAP_S`` of
    quiet (12 s), once answering from a graph that had not yet shown the node it asked for
    (seen once in CI). They count by their nodes now: complete after the 4.5 s of quiet.
    """
    from graph_helpers import Observer
    from sdbm_ros.tools.param import QUIET_CAP_S

    env = env_for(domain_id, tmp_path)
    obs = Observer(['/sdbm2'], domain_id)  # a node with endpoints on the graph
    try:
        t0 = time.monotonic()
        calls = [subprocess.Popen(
            [str(BIN / 'sdbm'), 'param', 'get', '/sdbm1/controller', 's_ref', '--timeout', '30'],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
        ) for _ in range(4)]
        for c in calls:
            _, err = c.communicate(timeout=60)
            assert c.returncode == 2 and err.startswith(
                'sdbm param: node /sdbm1/controller is not on the graph'), err
        took = time.monotonic() - t0
        # four starting together on 2 cores: about 2 s to start rclpy, then 4.5 s of quiet
        # (measured 6.5-7 s beside the rail grid's two processes); counted as one, the quiet
        # cap after the start: 15.8 s
        assert took < QUIET_CAP_S, took
    finally:
        obs.close()
