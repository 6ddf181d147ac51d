"""
``sdbm demo``: the main job of the README.

1. the paper's section-4 analysis: Fig. 4 creep curves, Fig. 5 phase portrait
   and its stability table;
2. the design check of the shipped controller (section 5);
3. a run of the SDBM graph (two SDBMs, the paper's Fig. 6 scenario) recorded
   to a rosbag2 MCAP bag, then checked and plotted from the bag.

Exit code: non-zero if the graph run, the design check or the bag check fails.
"""

from __future__ import annotations

import argparse
from pathlib import Path
import shutil

from . import analyze


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        'demo',
        help='the main job: analysis figures, design check, a recorded and checked run',
        description='Write the Fig. 4/5 analysis, check the shipped design, run two SDBMs on the '
        'fig6 scenario recorded to OUT/bag, check and plot the bag.',
    )
    p.add_argument(
        '--out',
        default='out/demo',
        help='output directory (default out/demo; the bag is replaced)',
    )
    p.add_argument(
        '--scenario', default='fig6', help='scenario of the recorded run (default fig6)'
    )
    p.add_argument('--sdbms', type=int, default=2, help='SDBMs in the recorded run (default 2)')
    p.add_argument('--no-graph', action='store_true', help='only the offline analysis')
    p.set_defaults(func=cmd_demo)


def cmd_demo(args: argparse.Namespace) -> int:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    print('== Fig. 4: Polach creep force curves', flush=True)
    analyze.cmd_creep_curve(
        argparse.Namespace(
            sets=['dry', 'fig5', 'fig6', 'fig7'],
            speed=[20.0],
            s_max=1.0,
            output=str(out / 'fig4_creep_curve.png'),
            json=False,
        )
    )
    print('\n== Fig. 5: phase portrait and stability table', flush=True)
    ns = argparse.Namespace(
        brake=list(analyze.FIG5_BRAKE_TORQUES),
        drive=list(analyze.FIG5_DRIVE_TORQUES),
        set='fig5',
        v0=20.0,
        horizon=200.0,
        v_max=100.0,
        dt=0.01,
        output=str(out / 'fig5_phase_portrait.png'),
        json=False,
    )
    analyze.cmd_phase_portrait(ns)
    from . import design_cli

    print('\n== Design check of the shipped controller over the parameter box', flush=True)
    rc_design = design_cli.cmd_design(
        argparse.Namespace(
            config=None, json=False, plot=str(out / 'design'), suggest=False, no_nonlinear=False
        )
    )
    if args.no_graph:
        return rc_design
    from . import bag_cli, launch

    bag = out / 'bag'
    if bag.exists():
        shutil.rmtree(bag)
    print(
        f'\n== The SDBM graph: {args.sdbms} SDBM(s), scenario {args.scenario}, recorded to {bag}',
        flush=True,
    )
    largs = argparse.Namespace(
        sdbms=args.sdbms,
        scenario=args.scenario,
        params=None,
        duration=None,
        composed=True,
        sim_time=True,
        real_time_factor=1.0,
        record=str(bag),
        log_dir=str(out / 'launch'),
        quiet=False,
    )
    rc_launch = launch.cmd_launch(largs)
    if rc_launch != 0:
        print(f'sdbm demo: the graph run failed (exit code {rc_launch}); logs in {out / "launch"}')
        return rc_launch
    print('\n== sdbm bag info', flush=True)
    bag_cli.cmd_info(argparse.Namespace(bag=str(bag), json=False))
    print('\n== sdbm bag check', flush=True)
    rc_check = bag_cli.cmd_check(argparse.Namespace(bag=str(bag), criteria=None, json=False))
    print('\n== sdbm bag plot', flush=True)
    if args.sdbms > 1:
        # every SDBM ran the same scenario on the same rail in simulated time: their records are
        # the same (the check above judges each); one figure says it all
        print(f'the {args.sdbms} SDBMs ran the same scenario on the same rail: their records '
              'are identical; plotting /sdbm1 (sdbm bag plot --sdbm N for another)')
    bag_cli.cmd_plot(
        argparse.Namespace(
            bag=str(bag), sdbm=1 if args.sdbms > 1 else None, output=str(out / 'run.png'),
            s_ref=None, v_s_ref=None,
        )
    )
    bag_cli.cmd_export(argparse.Namespace(bag=str(bag), csv=str(out / 'run.csv')))
    return rc_check or rc_design
