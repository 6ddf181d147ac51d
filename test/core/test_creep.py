"""Tier (a): Polach creep force, eqs. (12)-(15), (40)."""

import math

import numpy as np
import pytest
from sdbm_ros.core import creep as cr
from sdbm_ros.core.config import config_path, creep_sets_from_yaml, resolve_creep
from sdbm_ros.core.errors import ConfigError


def test_eq12_13_against_hand_computed_values():
    p = cr.NAMED_SETS['fig6']  # mu0=0.1, A=0.4, B=0.6
    s, v_s = 0.01, 0.2
    mu = 0.1 * (0.6 * math.exp(-0.6 * 0.2) + 0.4)  # eq. (13)
    shape = 2 / math.pi * (2.5 / (1 + 2.5**2) + math.atan(1.0))  # eq. (12), KA s = 2.5, KS s = 1
    assert cr.creep_force(s, v_s, p) == pytest.approx(mu * shape, rel=1e-14)
    assert cr.friction_coefficient(0.0, p) == pytest.approx(p.mu0)
    assert cr.friction_coefficient(1e9, p) == pytest.approx(
        p.A * p.mu0
    )  # eq. (14): mu_inf = A mu0


def test_large_creepage_tends_to_mu():
    p = cr.NAMED_SETS['dry']
    assert abs(cr.shape(1e6, p) - 1.0) < 1e-5
    assert cr.creep_force(-1e6, 0.0, p) == pytest.approx(-p.mu0, rel=1e-5)


@pytest.mark.parametrize('name', sorted(cr.NAMED_SETS))
def test_scalar_partials_match_vector_code_and_finite_differences(name):
    p = cr.NAMED_SETS[name]
    rng = np.random.default_rng(1)
    for s, v_s in zip(rng.uniform(-1, 1, 50), rng.uniform(-10, 10, 50)):
        f, fs, fv = cr.creep_force_partials(s, v_s, p)
        assert f == pytest.approx(float(cr.creep_force(s, v_s, p)), rel=1e-12, abs=1e-15)
        h = 1e-7
        assert fs == pytest.approx(
            (cr.creep_force(s + h, v_s, p) - cr.creep_force(s - h, v_s, p)) / (2 * h),
            rel=1e-5,
            abs=1e-8,
        )
        assert fv == pytest.approx(
            (cr.creep_force(s, v_s + h, p) - cr.creep_force(s, v_s - h, p)) / (2 * h),
            rel=1e-5,
            abs=1e-8,
        )


def test_full_curve_slope_is_the_derivative_of_the_curve():
    p = cr.NAMED_SETS['fig7']
    s = np.linspace(-0.8, 0.8, 161)
    s = s[np.abs(s) > 1e-3]
    h = 1e-7
    num = (cr.creep_force_curve(s + h, 15.0, p) - cr.creep_force_curve(s - h, 15.0, p)) / (2 * h)
    np.testing.assert_allclose(cr.creep_force_curve_slope(s, 15.0, p), num, rtol=1e-5, atol=1e-7)


def test_eq40_is_the_slope_of_eq15_and_approximates_the_full_curve_beyond_0p1():
    p = cr.NAMED_SETS['dry']
    v = 20.0
    s = np.concatenate([np.linspace(-1, -0.15, 40), np.linspace(0.15, 1, 40)])
    h = 1e-7
    num = (cr.creep_force_approx(s + h, v, p) - cr.creep_force_approx(s - h, v, p)) / (2 * h)
    np.testing.assert_allclose(cr.creep_force_approx_slope(s, v, p), num, rtol=1e-5)
    # (15) holds for |s| > 0.1 to a few per cent of mu0 (the paper's claim |f_x| ~ mu)
    err = np.abs(cr.creep_force_curve(s, v, p) - cr.creep_force_approx(s, v, p))
    assert err.max() < 0.05 * p.mu0
    # ... but not near s = 0, where (12) rises steeply
    assert (
        abs(cr.creep_force_curve(0.002, v, p) - cr.creep_force_approx(0.002, v, p)) > 0.3 * p.mu0
    )


def test_peak_is_where_the_slope_changes_sign():
    p = cr.NAMED_SETS['fig5']
    s_pk, f_pk = cr.peak(20.0, p)
    assert 0.01 < s_pk < 0.1
    assert (
        cr.creep_force_curve_slope(s_pk * 0.99, 20.0, p)
        > 0
        > cr.creep_force_curve_slope(s_pk * 1.01, 20.0, p)
    )
    grid = np.linspace(0, 1, 200001)
    assert f_pk == pytest.approx(cr.creep_force_curve(grid, 20.0, p).max(), rel=1e-6)
    s_dn, f_dn = cr.peak(20.0, p, sign=-1.0)
    assert s_dn == pytest.approx(-s_pk) and f_dn == pytest.approx(-f_pk)


def test_shipped_yaml_holds_the_papers_sets():
    sets = creep_sets_from_yaml(config_path('creep_sets.yaml'))
    assert sets == cr.NAMED_SETS


def test_yaml_single_set_and_errors_name_the_field(tmp_path):
    f = tmp_path / 'wet.yaml'
    f.write_text('mu0: 0.08\nA: 0.5\nB: 0.7\n')
    assert resolve_creep(str(f)) == {'wet': cr.PolachParams(mu0=0.08, A=0.5, B=0.7)}
    f.write_text('mu0: 0.08\nA: 1.5\nB: 0.7\n')
    with pytest.raises(ConfigError, match=r"wet.yaml.*'A'"):
        resolve_creep(str(f))
    f.write_text('mu0: 0.08\nB: 0.7\nKZ: 3\n')
    with pytest.raises(ConfigError, match=r'unknown creep parameter.*KZ'):
        resolve_creep(str(f))
    f.write_text('mu0: [0.08\n')
    with pytest.raises(ConfigError, match='not valid YAML'):
        resolve_creep(str(f))
    with pytest.raises(ConfigError, match='neither a creep set'):
        resolve_creep('icy')
