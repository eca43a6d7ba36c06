"""The statistical rules of the paper's claims, on points whose verdict is known by construction."""

import pytest

from jamanalysis.paper.rules import FAILS, HOLDS, INCONCLUSIVE, minimum, trend
from jamanalysis.paper.select import Point


def pts(means, std=0.001, n=3, xs=None):
    xs = xs or [10.0 ** (-k) for k in range(len(means), 0, -1)]
    return [Point(x, m, std, n, n, n) for x, m in zip(xs, means)]


def test_trend_holds_for_a_clearly_increasing_curve():
    v, why = trend(pts([0.60, 0.61, 0.62, 0.63]), +1)
    assert v == HOLDS, why


def test_trend_fails_on_one_reversal_beyond_two_sigma():
    # 0.61 -> 0.60 reverses by 0.01 = 7 combined sigma (sigma_c = 0.0014)
    v, why = trend(pts([0.60, 0.61, 0.60, 0.63]), +1)
    assert v == FAILS and "reversal" in why


def test_trend_tolerates_a_reversal_within_two_sigma():
    # reversal of 0.002 < 2 * 0.0014
    v, _ = trend(pts([0.60, 0.612, 0.610, 0.63]), +1)
    assert v == HOLDS


def test_trend_of_a_flat_curve_is_inconclusive():
    v, why = trend(pts([0.600, 0.6005, 0.6001]), +1)
    assert v == INCONCLUSIVE and "flat" in why


def test_trend_direction_matters():
    assert trend(pts([0.63, 0.62, 0.61]), -1)[0] == HOLDS
    assert trend(pts([0.63, 0.62, 0.61]), +1)[0] == FAILS


@pytest.mark.parametrize("means,std,n,reason", [
    ([0.6, 0.61], 0.001, 3, "needs 3"),
    ([0.6, 0.61, 0.62], None, 1, "fewer than 2 seeds"),
])
def test_rules_need_three_points_with_a_scatter(means, std, n, reason):
    for rule in (lambda p: trend(p, +1), minimum):
        v, why = rule(pts(means, std=std, n=n))
        assert v == INCONCLUSIVE and reason in why


def test_minimum_holds_for_a_significant_dip():
    v, why = minimum(pts([0.62, 0.60, 0.61, 0.63]))
    assert v == HOLDS and "minimum at" in why


def test_minimum_fails_for_a_monotonic_curve_and_is_inconclusive_within_noise():
    assert minimum(pts([0.60, 0.61, 0.62, 0.63]))[0] == FAILS
    # a dip of 0.002 with sigma 0.002 per point: neither a minimum nor monotonic
    assert minimum(pts([0.600, 0.598, 0.601], std=0.002))[0] == INCONCLUSIVE


def test_missing_means_are_left_out():
    p = pts([0.60, 0.61, 0.62, 0.63])
    p[1].mean = None
    assert trend(p, +1)[0] == HOLDS
    p[2].mean = None
    assert trend(p, +1)[0] == INCONCLUSIVE
