"""Saturations: derivatives up to 3rd order and the integral against finite differences; bounds."""

import math

import numpy as np
import pytest

from fmu_controller.errors import ParameterError
from fmu_controller.saturation import SATURATION_KINDS, make_saturation

KINDS = sorted(SATURATION_KINDS)


def _points(rng, scale):
    return np.concatenate([rng.normal(0.0, scale, 40), [0.0, 1e-9, -3.0 * scale, 50.0 * scale]])


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("slope, bound", [(1.0, 1.0), (2.5, 0.7), (0.3, 4.0)])
def test_derivatives_match_central_differences(kind, slope, bound):
    sat = make_saturation(kind, slope, bound)
    rng = np.random.default_rng(1)
    h = 1e-5 * bound / slope
    for s in _points(rng, bound / slope):
        d = sat.derivatives(s)
        dp = sat.derivatives(s + h)
        dm = sat.derivatives(s - h)
        for order in range(3):
            fd = (dp[order] - dm[order]) / (2 * h)
            scale = slope ** (order + 1) / bound**order
            assert d[order + 1] == pytest.approx(fd, abs=1e-7 * scale), (kind, s, order)
        fd_int = (sat.integral(s + h) - sat.integral(s - h)) / (2 * h)
        assert d[0] == pytest.approx(fd_int, abs=1e-7 * bound)


@pytest.mark.parametrize("kind", KINDS)
def test_family_properties(kind):
    sat = make_saturation(kind, 1.7, 0.9)
    for s in np.linspace(-1e4, 1e4, 2001):
        chi, d1, _, _ = sat.derivatives(s)
        assert abs(chi) < 0.9 or (abs(s) > 10 and abs(chi) <= 0.9)
        assert 0.0 < d1 <= 1.7 or abs(s) > 10  # far out the slope underflows towards 0
        if s != 0.0:
            assert chi * s > 0.0
        assert sat.integral(s) >= 0.0
    assert sat.derivatives(0.0)[1] == pytest.approx(1.7)
    assert sat.integral(1e300) < math.inf


@pytest.mark.parametrize("kind", KINDS)
def test_integral_closed_form_against_quadrature(kind):
    from scipy.integrate import quad

    sat = make_saturation(kind, 2.0, 0.5)
    for s in (-3.0, -0.1, 0.2, 1.0, 7.0):
        ref, _ = quad(sat.value, 0.0, s, epsabs=1e-13, epsrel=1e-13)
        assert sat.integral(s) == pytest.approx(ref, rel=1e-10, abs=1e-14)


@pytest.mark.parametrize("slope, bound", [(0.0, 1.0), (-1.0, 1.0), (1.0, 0.0), (1.0, math.nan), (math.inf, 1.0)])
def test_invalid_parameters_are_refused(slope, bound):
    with pytest.raises(ParameterError, match=r"(sigma_gain|sigma_bound) = .* must be"):
        make_saturation("sqrt", slope, bound, "sigma_gain", "sigma_bound")


def test_unknown_kind_is_refused():
    with pytest.raises(ParameterError, match="'cubic'"):
        make_saturation("cubic", 1.0, 1.0)


@pytest.mark.parametrize("kind", KINDS)
def test_with_integral_agrees_with_separate_calls(kind):
    sat = make_saturation(kind, 1.9, 0.6)
    for s in (-1e5, -2.0, -1e-3, 0.0, 0.4, 3.0, 1e300):
        assert sat.with_integral(s) == (*sat.derivatives(s), sat.integral(s))
