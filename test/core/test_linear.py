"""Tier (a): linearisation (33)-(53) and pole bounds (42)-(47) against brute force and scipy."""

import math

import numpy as np
import pytest
from scipy import signal
from sdbm_ros.core import linear as lin
from sdbm_ros.core.creep import creep_force_curve, NAMED_SETS
from sdbm_ros.core.errors import ConfigError
from sdbm_ros.core.vehicle import VehicleParams

VP = VehicleParams()
BOX = lin.ParameterBox(
    mu0=(0.1, 0.15), A=(0.15, 0.4), B=(0.6, 0.95), k=(0.9, 1.1), s0=(0.1, 0.4), v=(0.8333, 40.0)
)


@pytest.mark.parametrize('v', np.geomspace(0.5, 60.0, 25))
def test_closed_form_bounds_agree_with_brute_force(v):
    bmin, bmax, _, _ = lin.sigma_brute_force(float(v), BOX)
    # the brute force samples a grid: it can only be inside the closed-form bounds, and close to
    # them
    assert lin.sigma_min(v, BOX) <= bmin * (1 + 1e-12)
    assert lin.sigma_max(v, BOX) >= bmax * (1 - 1e-12)
    assert bmin == pytest.approx(float(lin.sigma_min(v, BOX)), rel=1e-9)  # attained at corners
    assert bmax == pytest.approx(
        float(lin.sigma_max(v, BOX)), rel=1e-4
    )  # interior B = 1/(s v): grid resolution


def test_bounds_on_another_box_with_wide_B():
    box = lin.ParameterBox(
        mu0=(0.05, 0.3), A=(0.0, 0.7), B=(0.2, 3.0), k=(1.0, 1.0), s0=(0.1, 0.9), v=(0.3, 80.0)
    )
    for v in np.geomspace(0.3, 80.0, 30):
        bmin, bmax, _, _ = lin.sigma_brute_force(float(v), box, n=301)
        assert bmin == pytest.approx(float(lin.sigma_min(v, box)), rel=1e-9)
        assert bmax == pytest.approx(float(lin.sigma_max(v, box)), rel=2e-4)


def test_transition_speed_eq43_is_where_the_lower_bound_switches():
    vT = lin.transition_speed(BOX)
    zmin = BOX.k[0] * BOX.mu0[0] * (1 - BOX.A[1])
    g = lambda B, v: zmin * B * math.exp(-B * BOX.s0[1] * v)  # noqa: E731
    assert g(BOX.B[0], vT) == pytest.approx(g(BOX.B[1], vT), rel=1e-12)


def test_pole_range_eq47_and_eq36():
    lo, hi = lin.pole_range(BOX, VP)
    c = VP.g / (VP.lam - 1)
    assert hi == pytest.approx(c * float(lin.sigma_max(BOX.v[0], BOX)))
    assert lo == pytest.approx(c * float(lin.sigma_min(BOX.v[1], BOX)))
    assert float(lin.pole(0.1, VP)) == pytest.approx(9.81 / 0.1 * 0.1)


def test_sigma_full_matches_a_numerical_slope_and_eq40_where_15_holds():
    cp = NAMED_SETS['fig6']
    v, k = 20.0, 1.0
    for s0 in (0.15, 0.2, 0.3):
        h = 1e-6
        slope = (creep_force_curve(s0 + h, v, cp) - creep_force_curve(s0 - h, v, cp)) / (2 * h)
        assert float(lin.sigma_full(v, s0, cp, k)) == pytest.approx(-k / v * slope, rel=1e-5)
        # (15) holds here to ~10 %: the shape function's residual slope makes the full curve a
        # little flatter
        assert float(lin.sigma_full(v, s0, cp, k)) == pytest.approx(
            float(lin.sigma_approx(v, s0, cp.mu0, cp.A, cp.B, k)), rel=0.15
        )
    assert float(lin.sigma_from_eq40(v, 0.3, cp, k)) == pytest.approx(
        float(lin.sigma_approx(v, 0.3, cp.mu0, cp.A, cp.B, k))
    )
    # near the peak the full slope is positive (stable branch): sigma < 0, which (40) never shows
    assert (
        float(lin.sigma_full(v, 0.005, cp, k))
        < 0
        < float(lin.sigma_approx(v, 0.005, cp.mu0, cp.A, cp.B, k))
    )


def test_transfer_functions_eq35_38_39_50_51():
    v, p = 5.0, 4.0
    n2, d2 = lin.g_wr2(v, p, VP)
    n1, d1 = lin.g_wr1(p, VP)
    np.testing.assert_allclose(n2 * v, n1)  # eq. (39)
    np.testing.assert_allclose(d1, [1.0, -p])  # pole (36) at p
    ns, ds = lin.g_sk(p, 0.008, VP)
    nl, dl = lin.g_sl(v, p, 0.07, VP)
    np.testing.assert_allclose(np.sort(np.roots(ds)), np.sort([p, -1 / 0.008]))
    assert ns[-1] < 0 < nl[-1]  # G_SK = -G_D G_WR1, G_SL = +G_B G_WR2
    w = 3.0
    _, h = signal.freqs(nl, dl, worN=[w])
    assert h[0] == pytest.approx((VP.eta / v) / (1j * w - p) / (0.07j * w + 1), rel=1e-12)


def test_box_from_yaml_errors_name_the_field():
    with pytest.raises(ConfigError, match='s0'):
        lin.ParameterBox.from_mapping({**BOX.as_dict(), 's0': [0.05, 0.4]})
    with pytest.raises(ConfigError, match="missing field.*'B'"):
        d = BOX.as_dict()
        del d['B']
        lin.ParameterBox.from_mapping(d)
    with pytest.raises(ConfigError, match='mu0 must be'):
        lin.ParameterBox.from_mapping({**BOX.as_dict(), 'mu0': [0.2, 0.1]})
    assert BOX.contains(NAMED_SETS['fig6']) and BOX.contains(NAMED_SETS['fig7'])
