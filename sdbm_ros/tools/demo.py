"""``sdbm demo``: the main job of the README.

Reproduces the paper's section-4 analysis (Fig. 4, Fig. 5 and its stability
table) into an output directory.
"""
from __future__ import annotations

import argparse
from pathlib import Path

from . import analyze


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="the main job: analysis figures, and a recorded, checked run",
                       description="Write the Fig. 4 creep curves and the Fig. 5 phase portrait "
                                   "with its stability table into OUT.")
    p.add_argument("--out", default="out/demo", help="output directory (default out/demo)")
    p.set_defaults(func=cmd_demo)


def cmd_demo(args: argparse.Namespace) -> int:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    print("== Fig. 4: Polach creep force curves")
    analyze.cmd_creep_curve(argparse.Namespace(sets=["dry", "fig5", "fig6", "fig7"], speed=[20.0], s_max=1.0,
                                               output=str(out / "fig4_creep_curve.png"), json=False))
    print("\n== Fig. 5: phase portrait and stability table")
    ns = argparse.Namespace(brake=list(analyze.FIG5_BRAKE_TORQUES), drive=list(analyze.FIG5_DRIVE_TORQUES),
                            set="fig5", v0=20.0, horizon=200.0, v_max=100.0, dt=0.01,
                            output=str(out / "fig5_phase_portrait.png"), json=False)
    analyze.cmd_phase_portrait(ns)
    return 0
