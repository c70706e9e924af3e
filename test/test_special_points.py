"""The root finder and test function that locate special points on a branch (special_points)."""

import math

import pytest

from shimmy_ros.core.analysis import special_points as sp

#: The root of cos(x) = x (the Dottie number, OEIS A003957).
DOTTIE = 0.7390851332151607


def _counted(func):
    calls = []

    def wrapped(x):
        calls.append(x)
        return func(x), x
    return wrapped, calls


def test_bracketed_root_finds_the_dottie_number_in_a_few_evaluations():
    func, calls = _counted(lambda x: math.cos(x) - x)
    x, value, payload = sp.bracketed_root(func, 0.0, 1.0, 1.0, math.cos(1.0) - 1.0)
    assert abs(x - DOTTIE) < 1e-9
    assert abs(value) < 1e-9 and payload == x
    assert len(calls) <= 12


def test_bracketed_root_is_superlinear_on_a_lopsided_function():
    # plain regula falsi keeps one end fixed and crawls here; the Illinois variant does not
    func, calls = _counted(lambda x: x ** 10 - 0.5)
    x, _, _ = sp.bracketed_root(func, 0.0, 1.5, -0.5, 1.5 ** 10 - 0.5)
    assert x == pytest.approx(0.5 ** 0.1, abs=1e-8)
    assert len(calls) <= 30
    assert all(0.0 < c < 1.5 for c in calls)           # never leaves the bracket


def test_bracketed_root_needs_a_sign_change():
    with pytest.raises(ValueError, match='no sign change'):
        sp.bracketed_root(lambda x: (x, None), 1.0, 2.0, 1.0, 2.0)


def test_bracketed_root_stops_at_a_point_it_cannot_evaluate_and_keeps_the_best():
    x, value, payload = sp.bracketed_root(lambda s: None, 0.0, 1.0, -1.0, 0.5, 'hi')
    assert (x, value, payload) == (1.0, 0.5, 'hi')


def test_the_crossing_test_function_ranks_multipliers_by_modulus():
    mus = [0.3, 0.5 + 0.5j, 1.2, 0.5 - 0.5j]
    assert sp.crossing_test_function(mus, 0) == pytest.approx(math.log(1.2))
    assert sp.crossing_test_function(mus, 1) == pytest.approx(math.log(math.sqrt(0.5)))
    assert sp.crossing_test_function(mus, 2) == pytest.approx(math.log(math.sqrt(0.5)))
    assert sp.crossing_test_function(mus, 3) == pytest.approx(math.log(0.3))
    assert sp.crossing_test_function(mus, 4) == -math.inf
