"""
The paper's section 5 (Figs. 6 and 7), reproduced with the offline closed loop.

The offline loop is bit-identical to a simulated-time graph run (test/system),
so what holds here holds for the nodes.  Both scenarios must show both loops
acting, as the paper's section 5 says: the creep velocity loop while driving
(wheelskid protection) and the creepage loop while braking (wheelslide
protection), each holding its reference.
"""

import numpy as np
import pytest
from sdbm_ros.core.closed_loop import simulate_scenario
from sdbm_ros.core.config import config_path
from sdbm_ros.core.design import load_design_config, verify_loop
from sdbm_ros.core.scenario import load_scenario

SHIPPED = load_design_config(config_path('design.yaml'))
PAPER = load_design_config(config_path('design_paper.yaml'))


def _held(tr, mode, signal, ref, settle=1.0, above=2.0):
    """Select the samples of ``mode`` from ``settle`` s after it started, above ``above`` m/s."""
    on = tr.mode == mode
    assert on.any(), f'{mode} never active'
    t_on = tr.t[np.argmax(on)]
    sel = on & (tr.t >= t_on + settle) & (tr.v > above)
    assert sel.sum() > 100, f'{mode} active for {sel.sum()} settled samples only'
    ref = np.broadcast_to(ref, signal.shape)  # the reference the loop used at each sample
    return float(np.mean(signal[sel] - ref[sel])), float(sel.sum() * (tr.t[1] - tr.t[0]))


@pytest.mark.parametrize('scenario', ['fig6', 'fig7'])
# the lead alone (the paper) leaves a steady-state error: s about 0.2 for s_R = 0.3 on fig6
@pytest.mark.parametrize('which,tol_s,tol_vs', [('shipped', 0.005, 0.05), ('paper', 0.15, 0.3)])
def test_both_loops_act_and_hold_their_references(scenario, which, tol_s, tol_vs):
    _, setup, _ = SHIPPED if which == 'shipped' else PAPER
    p = setup.controller
    tr = simulate_scenario(setup, load_scenario(scenario))
    driving, braking = tr.demand > 0, tr.demand < 0
    # the skid loop acts while driving, the slide loop while braking, never the other way round
    assert set(tr.mode[driving & (tr.mode == 'skid_protection')]) == {'skid_protection'}
    assert not (braking & (tr.mode == 'skid_protection')).any()
    assert not (driving & (tr.mode == 'slide_protection')).any()
    # against the active references (the shipped one seeks the peak; the paper's is fixed)
    e_vs, t_vs = _held(tr, 'skid_protection', tr.v_s, tr.v_s_ref, above=0.0)
    e_s, t_s = _held(tr, 'slide_protection', tr.s, tr.s_ref)
    if which == 'paper':
        assert np.all(tr.s_ref == p.s_ref) and np.all(tr.v_s_ref == p.v_s_ref)
    assert abs(e_vs) < tol_vs, f'{which} on {scenario}: mean v_s - v_s,R = {e_vs:.3f} m/s'
    assert abs(e_s) < tol_s, f'{which} on {scenario}: mean s - s_R = {e_s:.4f}'
    assert t_vs > 1.0 and t_s > 1.0
    # and the train stops without a locked wheel above the cut-off speed
    assert tr.v[-1] < 0.05
    assert not ((tr.s > 0.9) & braking & (tr.v > p.v_cutoff)).any()


def test_the_paper_controller_is_the_lead_alone_with_a_fixed_gain_and_passes_the_design_check():
    spec, setup, _ = PAPER
    for kind in ('wsp', 'wkp'):
        loop = getattr(setup.controller, kind)
        assert loop.T_I == 0.0 and loop.schedule == 'none'
        rep = verify_loop(kind, spec)
        assert rep.passed, f'{kind}: {rep.failures[:3]}'
    # it differs from the shipped controller only in the controller's gains
    _, shipped, _ = SHIPPED
    assert (
        setup.vehicle == shipped.vehicle
        and setup.brake == shipped.brake
        and setup.drive == shipped.drive
    )
    assert setup.controller.s_ref == shipped.controller.s_ref


def test_a_fixed_creepage_gain_too_low_for_high_speed_fails_the_design_check():
    """
    The paper's argument.

    The loop gain K_R eta / v falls with v, so a fixed K_R must be high enough for the fastest
    point of the box; the shipped lead's K_R at v_min (5170) fails at a few m/s.
    """
    spec, _, _ = load_design_config(config_path('design_unscheduled.yaml'))
    rep = verify_loop('wsp', spec)
    assert not rep.passed
    assert min(f.v for f in rep.failures) > spec.box.v[0]


@pytest.mark.parametrize('scenario,most', [('fig6', 8), ('fig7', 8), ('low_adhesion_stop', 6)])
def test_the_loop_does_not_chatter_between_modes(scenario, most):
    """
    A handful of mode changes per run.

    (traction -> skid protection -> braking -> slide protection -> low speed), not a change every
    few samples.
    """
    _, setup, _ = SHIPPED
    tr = simulate_scenario(setup, load_scenario(scenario))
    changes = int((tr.mode[1:] != tr.mode[:-1]).sum())
    assert changes <= most, (
        changes,
        [
            (float(t), str(m))
            for t, m, c in zip(tr.t[1:], tr.mode[1:], tr.mode[1:] != tr.mode[:-1])
            if c
        ],
    )
