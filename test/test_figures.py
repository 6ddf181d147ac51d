"""
The figures explain themselves (issue #11): the elements a reader needs are there.

Every figure was also looked at; these tests keep the elements from getting lost.
"""

import matplotlib

matplotlib.use('Agg')

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from sdbm_ros.core.config import config_path  # noqa: E402
from sdbm_ros.core.creep import NAMED_SETS  # noqa: E402
from sdbm_ros.core.design import (  # noqa: E402
    load_design_config,
    nyquist_count,
    open_loop,
    verify_loop,
)


def _labels(ax):
    leg = ax.get_legend()
    return [t.get_text() for t in leg.get_texts()] if leg else []


def test_fig4_names_every_curve_by_set_and_speed_and_marks_the_peaks():
    from sdbm_ros.tools.analyze import creep_figure

    fig, peaks = creep_figure(
        {'dry': NAMED_SETS['dry'], 'fig7': NAMED_SETS['fig7']}, [5.0, 20.0], 1.0
    )
    labels = _labels(fig.axes[0])
    for name in ('dry', 'fig7'):
        for v in ('5', '20'):
            assert f'{name}, v = {v} m/s: full curve (12)-(13)' in labels
            assert f'{name}, v = {v} m/s: approximation (15), |s| >= 0.1' in labels
    assert any('peak' in lb for lb in labels) and len(peaks) == 8
    # the approximations of one set at two speeds look different (they lie on the full curves)
    approx = {
        ln.get_label(): (ln.get_marker(), ln.get_linestyle())
        for ln in fig.axes[0].get_lines()
        if 'approximation' in ln.get_label()
    }
    assert approx['fig7, v = 5 m/s: approximation (15), |s| >= 0.1'] != approx[
        'fig7, v = 20 m/s: approximation (15), |s| >= 0.1'
    ]
    assert len({m for m, _ in approx.values()}) == 2


def test_fig5_has_distinct_colours_and_outcomes_in_words():
    from sdbm_ros.core.phase import FIG5_VEHICLE, run_constant_torque
    from sdbm_ros.tools.analyze import phase_figure

    cp = NAMED_SETS['fig5']
    runs = [
        run_constant_torque(0.0, tb, FIG5_VEHICLE, cp, v0=20.0, dt=0.02, horizon=30.0, v_max=100.0)
        for tb in (2000.0, 3500.0, 4000.0)
    ]
    runs += [
        run_constant_torque(td, 0.0, FIG5_VEHICLE, cp, v0=20.0, dt=0.02, horizon=30.0, v_max=100.0)
        for td in (1000.0, 3500.0)
    ]
    fig = phase_figure(runs, 'fig5', 20.0)
    ax = fig.axes[0]
    lines = [
        ln
        for ln in ax.get_lines()
        if not ln.get_label().startswith('_') and ln.get_label().startswith('T_')
    ]
    colours = [tuple(np.round(matplotlib.colors.to_rgba(ln.get_color()), 3)) for ln in lines]
    assert len(lines) == 5 and len(set(colours)) == 5  # no repeated colours
    labels = _labels(ax)
    assert any('stable to the end' in lb for lb in labels) and any(
        'unstable at once' in lb for lb in labels
    )
    assert not any(
        '_' in lb.split(':')[-1] for lb in labels if lb.startswith('T_')
    )  # words, not codes
    assert (
        len({ln.get_linewidth() for ln in lines if ln.get_linestyle() == '-'}) == 3
    )  # overlapping traces differ


@pytest.fixture(scope='module')
def design():
    spec, _, _ = load_design_config(config_path('design.yaml'))
    return spec, {k: verify_loop(k, spec) for k in ('wsp', 'wkp')}


def test_nyquist_count_obeys_the_argument_principle_for_stable_and_unstable_designs(design):
    spec, reps = design
    for kind, rep in reps.items():
        c = nyquist_count(*open_loop(kind, rep.worst.v, rep.worst.pole, spec))
        assert (
            c['Z'] == 0 and c['N'] == c['P'] >= 1
        )  # open-loop unstable, encircled as often as needed
    bad_spec, _, _ = load_design_config(config_path('design_unscheduled.yaml'))
    bad = verify_loop('wsp', bad_spec)
    c = nyquist_count(*open_loop('wsp', bad.worst.v, bad.worst.pole, bad_spec))
    assert c['Z'] >= 1 and c['N'] == c['P'] - c['Z']


def test_design_plots_carry_labels_margins_legend_and_colour_bar(design, tmp_path):
    from matplotlib import pyplot as plt
    from sdbm_ros.tools import design_cli

    spec, reps = design
    figs = []
    orig = plt.Figure.savefig

    def keep(self, *a, **k):  # look at the figure the tool saves (and save it as the tool does)
        figs.append(self)
        return orig(self, *a, **k)

    plt.Figure.savefig = keep
    try:
        files = design_cli._plots(spec, reps, tmp_path)
    finally:
        plt.Figure.savefig = orig
    assert {p.split('/')[-1] for p in files} == {
        'bode_worst_case.png',
        'nyquist_worst_case.png',
        'closed_loop_poles.png',
    }
    bode, nyq, poles = figs
    texts = [t.get_text() for a in bode.axes for t in a.texts]
    assert any(t.startswith('PM ') for t in texts) and any(t.startswith('GM ') for t in texts)
    # the margin marked on the curve is the one the check reports (and the title says)
    for a, rep in zip(bode.axes[2:], reps.values()):
        marked = [t.get_text() for t in a.texts if t.get_text().startswith('PM ')]
        assert marked and marked[0].split()[1] == f'{rep.worst.phase_margin_deg:.1f}', marked
    assert any('gain crossover' in lb for a in bode.axes for lb in _labels(a))
    for a in nyq.axes:
        assert a.get_xlabel() == 'Re L' and a.get_ylabel() == 'Im L' and '-1' in _labels(a)
        assert 'encirclement' in a.get_title() and 'Z = P - N = 0' in a.get_title()
    pole_axes = [a for a in poles.axes if a.get_xlabel() == 'Re z']
    assert len(pole_axes) == 4 and any('zoom near z = 1' in a.get_title() for a in pole_axes)
    assert any(
        'vehicle speed' in a.get_ylabel() for a in poles.axes if a not in pole_axes
    )  # the colour bar


def test_run_plot_has_the_mode_band_the_cut_off_and_the_run_references(tmp_path):
    from dataclasses import replace

    from sdbm_ros.bag.from_trace import setup_parameters, trace_to_bag
    from sdbm_ros.bag.reader import read_bag
    from sdbm_ros.core.closed_loop import simulate_scenario
    from sdbm_ros.core.scenario import load_scenario
    from sdbm_ros.tools.bag_cli import plot_run

    _, setup, _ = load_design_config(config_path('design.yaml'))
    c = setup.controller
    setup = replace(
        setup, controller=replace(c, s_ref=0.25, seek_b=replace(c.seek_b, enabled=False))
    )
    sc = load_scenario('fig6')
    bag = trace_to_bag(
        simulate_scenario(setup, sc),
        tmp_path / 'b',
        params=setup_parameters(setup, sc.creep),
        t0_ns=0,
    )
    run = read_bag(bag).runs['/sdbm1']
    fig = plot_run('/sdbm1', run, 0.0, (0.0, 25.0), True)
    # one quantity per panel (issue #20): speed [km/h], creep velocity (fig6 drives), creepage
    # (it brakes), torque, deceleration, the mode band; the distance run on the top axis
    by = {a.get_ylabel().split('\n')[0].split(' [')[0]: a for a in fig.axes}
    v_ax, tq_ax, band = by['speed'], by['torque'], by['mode']
    assert v_ax.get_ylabel() == 'speed [km/h]' and 'creep velocity' in by
    assert 'creepage s' in by and 'deceleration' in by
    assert [c.get_xlabel() for c in v_ax.child_axes] == ['distance run [m]']
    assert 'rail mu0' in v_ax.get_title()  # the rail it ran on, from the bag
    assert any('cut-off 3 km/h' in lb for lb in _labels(v_ax))
    modes = _labels(band)
    assert {'skid protection', 'slide protection', 'low speed'} <= set(modes)
    assert band.get_xlabel() == 'time [s], simulated clock' and band.get_xlim()[1] >= 25.0
    s_line = [ln for a in fig.axes for ln in a.get_lines() if ln.get_label().startswith('s_R')]
    assert s_line and np.nanmax(s_line[0].get_ydata()) == pytest.approx(
        0.25
    )  # the run's own reference
    assert 'as used' in s_line[0].get_label()  # the controller's published reference
    for a in (v_ax, tq_ax):  # legends outside the data
        assert a.get_legend().get_bbox_to_anchor().x0 > a.get_window_extent().x1 - 1
