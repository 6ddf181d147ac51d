"""
Rail conditions along the line (issue #10, first part).

Tracks, wheel positions, the offline loop.
"""

import numpy as np
import pytest
from sdbm_ros.core.closed_loop import simulate_scenario
from sdbm_ros.core.config import config_path
from sdbm_ros.core.creep import NAMED_SETS
from sdbm_ros.core.design import load_design_config
from sdbm_ros.core.errors import ConfigError
from sdbm_ros.core.scenario import load_scenario, scenario_from_mapping
from sdbm_ros.core.track import load_track, shipped_tracks, track_from_mapping

_, SETUP, _ = load_design_config(config_path('design.yaml'))


def test_a_track_gives_each_position_its_condition_sudden_or_blended():
    t = track_from_mapping(
        {
            'segments': [
                {'from': 0.0, 'condition': 'dry'},
                {'from': 100.0, 'condition': 'leaves'},
                {'from': 200.0, 'condition': {'mu0': 0.2, 'A': 0.4, 'B': 0.6}, 'transition': 50.0},
            ]
        },
        where='t.yaml',
    )
    assert t.creep_at(-30.0) == NAMED_SETS['dry']  # before the first segment: its condition
    assert t.creep_at(99.999) == NAMED_SETS['dry'] and t.creep_at(100.0) == NAMED_SETS['leaves']
    mid = t.creep_at(225.0)  # half way through the transition
    assert mid.mu0 == pytest.approx(0.5 * (0.08 + 0.2)) and mid.B == pytest.approx(
        0.5 * (0.8 + 0.6)
    )
    assert t.creep_at(250.0).mu0 == pytest.approx(0.2)
    assert t.drops() == [(100.0, 0.5, 0.08)]  # the gradual change is not a sudden drop


@pytest.mark.parametrize(
    'data,what',
    [
        ({'segments': []}, 'non-empty list'),
        ({'segments': [{'from': 0.0}]}, "missing field 'condition'"),
        ({'segments': [{'from': 0.0, 'condition': 'ice'}]}, "unknown condition 'ice'"),
        (
            {'segments': [{'from': 10.0, 'condition': 'dry'}, {'from': 5.0, 'condition': 'wet'}]},
            'positions must increase',
        ),
        ({'segments': [{'from': 0.0, 'condition': 'dry', 'transition': -1.0}]}, 'must be >= 0'),
        (
            {'segments': [{'from': 0.0, 'condition': 'dry', 'slope': 2.0}]},
            "unknown field(s) ['slope']",
        ),
        ({'segments': [{'from': 0.0, 'condition': 'dry', 'gradient': 99.0}]}, 'must be <= 60'),
        (
            {'segments': [{'from': 0.0, 'condition': 'oil', 'conditioning': {'per_pass': 1.5}}]},
            'per_pass: must be <= 1',
        ),
        (
            {'segments': [{'from': 0.0, 'condition': 'oil', 'conditioning': {'clean': 'dry'}}]},
            "unknown field(s) ['clean']",
        ),
    ],
)
def test_bad_track_files_are_named_with_the_field(data, what):
    with pytest.raises(ConfigError, match='t.yaml') as e:
        track_from_mapping(data, where='t.yaml')
    assert what in str(e.value)


def test_the_shipped_tracks_load_and_a_scenario_names_a_track_not_a_creep_set():
    assert {'sudden_drop', 'low_adhesion_recovery', 'long_low_adhesion'} <= set(shipped_tracks())
    for name in shipped_tracks():
        assert load_track(name).segments
    sc = load_scenario('track_sudden_drop')
    assert sc.track.name == 'sudden_drop' and sc.creep == NAMED_SETS['dry']
    assert (
        sc.wheel_position(1) == 0.0
        and sc.wheel_position(3) == 12.0
        and sc.wheel_position(5) == 0.0
    )
    with pytest.raises(ConfigError, match="either 'creep'"):
        scenario_from_mapping(
            {'creep': 'dry', 'track': 'sudden_drop', 'demand': [{'t': 0, 'torque': -1.0}]},
            where='s.yaml',
        )


def test_the_trailing_wheel_meets_the_drop_later_and_the_protection_recovers_within_a_second():
    """
    On the sudden-drop track no wheel locks.

    The creepage is back within 0.05 of s_R in < 1 s.
    """
    sc = load_scenario('track_sudden_drop')
    crossing, stop = {}, {}
    for idx in (1, 3):  # a leading and a trailing wheel (12 m behind)
        tr = simulate_scenario(SETUP, sc, idx)
        i0 = int(np.argmax(tr.x >= 120.0))
        crossing[idx] = tr.t[i0]
        assert tr.mode[i0 - 5] == 'braking'  # good adhesion before: no protection needed
        after = tr.t >= tr.t[i0]
        inband = np.abs(tr.s - tr.s_ref) <= 0.05  # the active reference
        j = next(j for j in range(i0, tr.t.size - 100) if inband[j:j + 100].all())
        assert tr.t[j] - tr.t[i0] < 1.0, tr.t[j] - tr.t[i0]  # measured: 0.6 s
        assert not ((tr.s > 0.9) & after & (tr.v > 1.0)).any()  # no lock-up
        stop[idx] = tr.x[-1]
    assert crossing[3] > crossing[1] + 0.5  # 12 m later at about 19 m/s
    # the same scenario on dry rail everywhere stops much shorter: the drop costs distance
    dry = simulate_scenario(
        SETUP,
        scenario_from_mapping(
            {
                'creep': 'dry',
                'initial': {'v': 25.0},
                'demand': [{'t': 0.0, 'torque': -4000.0, 'ramp': 0.5}],
                'end': {'max_duration': 80.0},
            },
            where='dry.yaml',
        ),
    )
    # (measured: dry 305 m against 456 m with the adaptive reference, 570 m with the paper's
    # fixed s_R = 0.3: the protection that uses the adhesion narrows the gap, the drop still costs)
    assert dry.x[-1] < 0.75 * stop[1]
