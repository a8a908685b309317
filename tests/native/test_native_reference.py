"""The C references (fmu_controller/native/qc_reference.h) against the Python specification
(fmu_controller.references, as configure() builds them from the flat parameters).

The C is compiled here with the system compiler (warnings as errors) and called through ctypes.
Agreement, measured on these seeded cases (x86-64, glibc 2.36, CPython 3.11, numpy 2.4 with OpenBLAS):

* hover, circle, figure-eight, helix: every sample field, the extremes, sup|p'_d| and the time span are
  the Python's bit for bit (the same operations in the same order, the same libm, math.hypot as CPython
  3.11 computes it).
* minimum snap: the Python takes M⁻¹ and G from np.linalg.inv and BLAS products, off the exact rationals
  by up to 8e-13 and 5e-11 relative, and differently on each CPU OpenBLAS picks kernels for; the C uses
  the exact rationals. Against the Python with those exact constants (its construction otherwise
  unchanged) the samples agree to 4e-12 to 2e-11 of each field's scale (its largest magnitude on the
  trajectory), 1.5e-10 for snap; against the shipped Python to 1e-10 (position) to 1.3e-8 (snap). What
  remains is rounding in the solve of a system of condition up to ~1e6: against an 80-bit solution the C's
  coefficients are as close as those of the Python with exact constants (and 1000x closer than the shipped
  Python's).
* extremes: on the same polynomials the C's real-root search and the Python's eigenvalues give the same
  values to the rounding noise of evaluating the norm from the polynomials; end to end to 4e-11 (exact
  constants) and 1.3e-9 (shipped).
* messages: identical, byte for byte, for every input the Python refuses while reading or checking the
  parameters; where the minimum-snap system is too badly conditioned, the text is the same but for the
  computed end value, and the boundary of that refusal differs (the Python's moves with its CPU).
"""

from __future__ import annotations

import ctypes
import math
import os
import re
import struct
import subprocess
import unicodedata

import numpy as np
import pytest

from native_reference_support import (
    COLUMNS, REFERENCE_SOURCES, SANITIZE_FLAGS, STRICT_FLAGS, Native, build, compiler, exact_hermite, field_scales, python_reference,
    minimum_snap, python_samples, python_with_exact_hermite, random_analytic, random_waypoints, references,
    sample_times,
    worst_relative,
)

pytestmark = pytest.mark.skipif(compiler() is None,
                                reason="no C compiler (cc, or $CC) here: the native references cannot be built")

DEFAULT = (0.0, 0.0, 1.0, 1.0, 10.0, 0.2, 0.0, 0.0)
G = 9.81
# |C - Python| / scale per field, scale the field's largest magnitude on the trajectory. The tolerances are
# about 10x the worst measured over the seeded cases below (in brackets); the differences come from the
# conditioning of the minimum-snap system (they grow with the ratio of adjacent durations, here up to 8).
TOLERANCE_EXACT = {  # against the Python with the exact M⁻¹ and G
    "position": 1e-10,  # [4.3e-12]
    "velocity": 1e-10,  # [6.6e-12]
    "acceleration": 1e-10,  # [4.8e-12]
    "jerk": 2e-10,  # [1.7e-11]
    "snap": 1e-9,  # [1.5e-10]
    "yaw": 1e-10, "yaw_rate": 1e-10, "yaw_acceleration": 1e-10,  # [2.9e-12, 4.1e-12, 4.3e-12]
}
TOLERANCE_SHIPPED = {  # against the shipped Python (its constants move with the CPU)
    "position": 2e-9,  # [1.3e-10]
    "velocity": 2e-9,  # [1.0e-10]
    "acceleration": 5e-9,  # [2.1e-10]
    "jerk": 2e-8,  # [9.6e-10]
    "snap": 2e-7,  # [1.3e-8]
    "yaw": 2e-9, "yaw_rate": 2e-9, "yaw_acceleration": 2e-9,  # [5.3e-11, 5.5e-11, 6.4e-11]
}
# The extremes, relative, end to end: exact constants 1e-9 [4.0e-11], shipped 1e-7 [1.3e-9]. On the same
# polynomials the C and the Python differ by the rounding noise of evaluating the norm from them (power form,
# large coefficients that cancel): within 8 eps sum|coefficients| of the worst segment [at most 0.02 of it].
TOLERANCE_EXTREMES_EXACT = 1e-9
TOLERANCE_EXTREMES_SHIPPED = 1e-7


def _within(worst, tolerances):
    return all(worst[name] <= tolerances[name] for name in worst)


@pytest.fixture(scope="module")
def native(tmp_path_factory):
    try:
        path = build(tmp_path_factory.mktemp("native"), sanitize=os.environ.get("QC_NATIVE_SANITIZE") == "1")
    except subprocess.CalledProcessError as error:
        pytest.fail(f"the C does not compile warning-free:\n{error.stderr}")
    return Native(path)


def _waypoint_cases(seed, count, low=2, high=200):
    """(text, times) for random waypoint sets of low to high segments (log-uniform, both ends included),
    half of them with yaw."""
    rng = np.random.default_rng(seed)
    sizes = [low, high] + [int(round(math.exp(rng.uniform(math.log(low), math.log(high))))) for _ in range(count - 2)]
    return [random_waypoints(rng, k, yaw=bool(i % 2), dt_low=0.3, dt_high=2.5) for i, k in enumerate(sizes)]


WAYPOINT_CASES = _waypoint_cases(7, 40)
SMALL_CASES = _waypoint_cases(8, 6, 3, 40)
_PYTHON = {}


def _python_references(text):
    """(shipped, with exact constants): the Python's references for a waypoint text, built once."""
    if text not in _PYTHON:
        shipped, message = python_reference("waypoints", DEFAULT, text)
        assert message is None
        with python_with_exact_hermite():
            exact, message = python_reference("waypoints", DEFAULT, text)
        assert message is None
        _PYTHON[text] = (shipped, exact)
    return _PYTHON[text]


# ---------------------------------------------------------------------------------------------
# Samples


def test_analytic_kinds_agree_bit_for_bit(native):
    """5000 random (kind, parameters, t): every sample field, the extremes, sup|p'_d| and the span."""
    rng = np.random.default_rng(1)
    for _ in range(5000):
        kind, numbers, t = random_analytic(rng)
        reference, message = python_reference(kind, numbers)
        assert message is None
        with native.reference(kind, numbers) as handle:
            c = native.samples(handle, [t])[0]
            p = python_samples(reference, [t])[0]
            assert np.array_equal(c, p), (kind, numbers, t, c - p)
            gravity = float(rng.uniform(1.0, 20.0))
            assert native.acceleration_extremes(handle, gravity) == reference.acceleration_norm_extremes(gravity)
            assert native.velocity_max(handle) == reference.velocity_norm_max()
            assert native.time_span(handle) == reference.time_span()


def _compare_waypoints(native, text, times, rng, samples, shipped=True):
    """(worst against the Python with exact constants, worst against the shipped Python or None), per field."""
    ts = sample_times(rng, times, samples)
    if shipped:
        python_shipped, python_exact = _python_references(text)
    else:
        with python_with_exact_hermite():
            python_exact, message = python_reference("waypoints", DEFAULT, text)
        assert message is None
    with native.reference("waypoints", DEFAULT, text) as handle:
        c = native.samples(handle, ts)
    p_exact = python_samples(python_exact, ts)
    outside = (ts < times[0]) | (ts >= times[-1])
    # Outside the span the reference holds the end waypoints: exactly the Python's.
    assert np.array_equal(c[outside], p_exact[outside])
    scales = field_scales(p_exact)
    return (worst_relative(c, p_exact, scales),
            worst_relative(c, python_samples(python_shipped, ts), scales) if shipped else None)


def _worst(results):
    return {name: max(r[name] for r in results) for name in COLUMNS}


def test_waypoint_samples_agree(native):
    """40 random waypoint sets of 2 to 200 segments (half with yaw), 100 times each: every field."""
    rng = np.random.default_rng(2)
    exact, shipped = zip(*(_compare_waypoints(native, text, times, rng, 100) for text, times in WAYPOINT_CASES))
    worst_exact, worst_shipped = _worst(exact), _worst(shipped)
    print("worst against exact constants", {k: f"{v:.1e}" for k, v in worst_exact.items()})
    print("worst against shipped Python", {k: f"{v:.1e}" for k, v in worst_shipped.items()})
    assert _within(worst_exact, TOLERANCE_EXACT), worst_exact
    assert _within(worst_shipped, TOLERANCE_SHIPPED), worst_shipped


@pytest.mark.parametrize("segments, yaw", [(1000, True), (1200, False)])
def test_large_waypoint_sets_agree(native, segments, yaw):
    """Against the Python with exact constants (the shipped constants are compared on the smaller sets)."""
    rng = np.random.default_rng(segments)
    text, times = random_waypoints(rng, segments, yaw, 0.3, 2.5)
    worst_exact, _ = _compare_waypoints(native, text, times, rng, 500, shipped=False)
    assert _within(worst_exact, TOLERANCE_EXACT), worst_exact


def test_hermite_constants_are_the_exact_rationals(native):
    inverse, cost = native.hermite()
    exact_inverse, exact_cost = exact_hermite()
    assert np.array_equal(inverse, exact_inverse)
    assert np.array_equal(cost, exact_cost)


def test_comparison_catches_a_perturbed_coefficient(native):
    """One coefficient scaled by 1 + 1e-6 (the constant term of one order, on the segment and axis where
    that derivative is largest at a waypoint): exactly that field fails the comparison."""
    text, times = WAYPOINT_CASES[1]
    rng = np.random.default_rng(3)
    ts = np.concatenate([sample_times(rng, times, 400), times[:-1]])
    p = python_samples(_python_references(text)[1], ts)
    scales = field_scales(p)
    at_waypoints = p[-(len(times) - 1):]
    for order, field in enumerate(("position", "velocity", "acceleration", "jerk", "snap")):
        segment, axis = np.unravel_index(np.argmax(np.abs(at_waypoints[:, COLUMNS[field]])), (len(times) - 1, 3))
        with native.reference("waypoints", DEFAULT, text) as handle:
            assert _within(worst_relative(native.samples(handle, ts), p, scales), TOLERANCE_EXACT)
            assert native.lib.qc_test_scale_coefficient(handle, int(segment), int(axis), order, 9 - order,
                                                        1.0 + 1e-6) == 0
            worst = worst_relative(native.samples(handle, ts), p, scales)
            assert [name for name, v in worst.items() if v > TOLERANCE_EXACT[name]] == [field], worst


def _float80_available():
    return np.finfo(np.longdouble).eps < 1e-18


def _coefficients_extended(times, values):
    """_minimum_snap_coefficients in numpy long double (the exact constants; dense elimination)."""
    ld = np.longdouble
    inverse, cost = (a.astype(ld) for a in exact_hermite())
    t, v = np.array(times, dtype=ld), np.array(values, dtype=ld)
    k, channels = len(t) - 1, v.shape[1]
    dur = np.diff(t) / (t[-1] - t[0])
    h = np.empty(k + 1, dtype=ld)
    h[0], h[-1] = dur[0], dur[-1]
    h[1:-1] = np.sqrt(dur[:-1] * dur[1:])
    orders = np.arange(5)
    scale = [np.concatenate([(dur[i] / h[i]) ** orders, (dur[i] / h[i + 1]) ** orders]) for i in range(k)]
    hess = [dur[i] ** -7 * (s[:, None] * cost * s[None, :]) for i, s in enumerate(scale)]
    u = np.zeros((k + 1, 5, channels), dtype=ld)
    u[:, 0, :] = v
    if k > 1:
        n = 4 * (k - 1)
        a, b = np.zeros((n, n), dtype=ld), np.zeros((n, channels), dtype=ld)
        f0, f1 = np.arange(1, 5), np.arange(6, 10)
        for j in range(1, k):
            hl, hr, r = hess[j - 1], hess[j], slice(4 * (j - 1), 4 * j)
            a[r, r] = hl[np.ix_(f1, f1)] + hr[np.ix_(f0, f0)]
            b[r] = -(hl[f1, 0][:, None] * v[j - 1] + hl[f1, 5][:, None] * v[j]) \
                - (hr[f0, 0][:, None] * v[j] + hr[f0, 5][:, None] * v[j + 1])
            if j < k - 1:
                a[r, 4 * j:4 * j + 4] = hr[np.ix_(f0, f1)]
                a[4 * j:4 * j + 4, r] = hr[np.ix_(f0, f1)].T
        for col in range(n):  # Gaussian elimination with partial pivoting
            p = col + int(np.argmax(np.abs(a[col:, col])))
            a[[col, p]], b[[col, p]] = a[[p, col]], b[[p, col]]
            factor = a[col + 1:, col] / a[col, col]
            a[col + 1:, col:] -= factor[:, None] * a[col, col:]
            b[col + 1:] -= factor[:, None] * b[col]
        x = np.zeros_like(b)
        for i in range(n - 1, -1, -1):
            x[i] = (b[i] - a[i, i + 1:] @ x[i + 1:]) / a[i, i]
        for j in range(1, k):
            u[j, 1:, :] = x[4 * (j - 1):4 * j]
    return np.array([(inverse @ (scale[i][:, None] * np.concatenate([u[i], u[i + 1]]))).T for i in range(k)])


@pytest.mark.skipif(not _float80_available(), reason="numpy's long double is not wider than double here")
def test_coefficients_as_accurate_as_the_python_with_exact_constants(native):
    """Against an 80-bit solution of the same system, the C's coefficients are within 4x the error of the
    Python's with exact constants (they take turns being closer), and far closer than the shipped
    Python's (measured: C 1.6e-12, exact-constant Python 1.0e-12, shipped Python 5.3e-10, worst over these
    sets, relative to each polynomial's largest coefficient)."""
    worst = {"c": 0.0, "exact": 0.0, "shipped": 0.0}
    for text, _ in SMALL_CASES:
        times, positions, yaws = references.parse_waypoints(text)
        if yaws is not None:
            positions = [(*p, y) for p, y in zip(positions, yaws)]
        truth = _coefficients_extended(times, positions)
        scale = np.abs(truth).max(axis=2, keepdims=True).astype(float)
        with native.reference("waypoints", DEFAULT, text) as handle:
            c = native.coefficients(handle)
        with python_with_exact_hermite():
            exact = minimum_snap._minimum_snap_coefficients(times, positions)
        shipped = minimum_snap._minimum_snap_coefficients(times, positions)
        for name, value in (("c", c), ("exact", exact), ("shipped", shipped)):
            error = float(np.max(np.abs((value.astype(np.longdouble) - truth).astype(float)) / scale))
            worst[name] = max(worst[name], error)
    print({k: f"{v:.1e}" for k, v in worst.items()})
    assert worst["c"] <= 4.0 * worst["exact"] + 1e-14
    assert worst["c"] < worst["shipped"]


# ---------------------------------------------------------------------------------------------
# Extremes


def _python_polynomials(reference, order):
    return np.array([[channel[order][::-1] for channel in channels[:3]] for _, _, channels in reference._segments])


def _relative(a, b):
    return abs(a - b) / abs(b)


def test_extremes_agree(native):
    """inf/sup |g e3 + p''_d| and sup |p'_d| for every waypoint set: the C root search on the Python's own
    polynomials against the Python's, and end to end; and the C's are extremes of its own polynomials
    (dense sampling never beats them)."""
    worst = {"same": 0.0, "exact": 0.0, "shipped": 0.0}
    eps = np.finfo(float).eps
    s = np.linspace(0.0, 1.0, 257)
    for text, _ in WAYPOINT_CASES:
        shipped, exact = _python_references(text)
        python = {name: (*ref.acceleration_norm_extremes(G), ref.velocity_norm_max())
                  for name, ref in (("exact", exact), ("shipped", shipped))}
        acc, vel = _python_polynomials(exact, 2), _python_polynomials(exact, 1)
        low, high = native.norm_extremes(acc, G)
        same = (min(low, G), max(high, G), native.norm_extremes(vel, 0.0)[1])
        acc[:, 2, 0] += G
        noise = [8 * eps * np.abs(a).sum(axis=(1, 2)).max() for a in (acc, acc, vel)]
        for got, expected, bound in zip(same, python["exact"], noise):
            assert abs(got - expected) <= bound + 1e-15 * abs(expected), (got, expected, bound)
            worst["same"] = max(worst["same"], abs(got - expected) / bound)
        with native.reference("waypoints", DEFAULT, text) as handle:
            c = (*native.acceleration_extremes(handle, G), native.velocity_max(handle))
            coefficients = native.coefficients(handle)
        for name, p in python.items():
            worst[name] = max(worst[name], *map(_relative, c, p))
        # Dense sampling of the C's own polynomials stays within [inf, sup] (1e-12 relative slack).
        inv = 1.0 / np.diff(np.array(references.parse_waypoints(text)[0]))
        powers = s[:, None] ** np.arange(8)
        falling = np.array([j * (j - 1) for j in range(2, 10)], dtype=float)
        a = np.einsum("sj,kcj->kcs", powers, coefficients[:, :3, 2:] * falling * (inv ** 2)[:, None, None])
        a[:, 2, :] += G
        norms = np.sqrt((a ** 2).sum(axis=1))
        assert norms.min() >= c[0] * (1 - 1e-12) and norms.max() <= c[1] * (1 + 1e-12)
    print({k: f"{v:.1e}" for k, v in worst.items()})
    assert worst["exact"] <= TOLERANCE_EXTREMES_EXACT, worst
    assert worst["shipped"] <= TOLERANCE_EXTREMES_SHIPPED, worst


def _hard_polynomial(rng, kind, width):
    """One segment's 3 channels (ascending) whose norm is hard to extremise: 0 plain, 1 passing within 1e-6
    of -offset e3 (a deep narrow dip), 2 a channel with a double zero and the others 1e-8 (f' with a
    near-triple root: f flat to rounding at its minimum), 3 nearly constant."""
    a = rng.normal(0, 10.0 ** rng.uniform(-2, 3), (3, width))
    offset = G if width == 8 else 0.0
    if kind == 1:
        s0 = rng.uniform(0, 1)
        a[:, 0] -= [np.polynomial.polynomial.polyval(s0, a[k]) for k in range(3)]
        a[2, 0] -= offset
        a[:, 0] += rng.normal(0, 1e-6, 3)
    elif kind == 2:
        s0 = rng.uniform(0, 1)
        a[0] = np.polynomial.polynomial.polymul(rng.normal(0, 1, width - 2), [s0 * s0, -2 * s0, 1])[:width]
        a[1:] *= 1e-8
    elif kind == 3:
        a[:, 1:] *= 1e-12
    return a, offset


def test_extremes_on_hard_polynomials(native):
    """400 single segments built to be hard: dense sampling (4001 points) never finds a value below the C's inf
    or above its sup (beyond 4 eps of the coefficients' sum), and the Python's are never closer to the truth.
    (A version that trusted Bernstein signs down to 8 eps missed minima of the near-triple-root kind by
    6.6e-13 of that sum; the Python's eigenvalues miss them by up to 1.2e-12.)"""
    rng = np.random.default_rng(12)
    s = np.linspace(0.0, 1.0, 4001)
    eps = np.finfo(float).eps
    for trial in range(400):
        width = 8 if trial % 2 else 9
        a, offset = _hard_polynomial(rng, trial % 4, width)
        low, high = native.norm_extremes(a[None], offset)
        shifted = a.copy()
        shifted[2, 0] += offset
        norms = np.sqrt(sum(np.polynomial.polynomial.polyval(s, shifted[k]) ** 2 for k in range(3)))
        tolerance = 4 * eps * np.abs(shifted).sum()
        assert norms.min() >= low - tolerance and norms.max() <= high + tolerance, (trial, low, norms.min())
        order = 2 if width == 8 else 1
        channels = tuple(tuple(tuple(a[k][::-1]) if n == order else None for n in range(5)) for k in range(3))
        p_low, p_high = minimum_snap._piecewise_norm_extremes([(0.0, 1.0, channels)], order, offset)
        assert low <= p_low + tolerance and high >= p_high - tolerance, (trial, low, p_low, high, p_high)


def test_extremes_catch_a_perturbed_acceleration(native):
    text, _ = WAYPOINT_CASES[3]
    expected = _python_references(text)[1].acceleration_norm_extremes(G)
    with native.reference("waypoints", DEFAULT, text) as handle:
        assert max(map(_relative, native.acceleration_extremes(handle, G), expected)) <= TOLERANCE_EXTREMES_EXACT
        for segment in range(native.lib.qc_test_segments(handle)):
            for channel in range(3):
                native.lib.qc_test_scale_coefficient(handle, segment, channel, 2, 7, 1.01)  # the constant term
        assert max(map(_relative, native.acceleration_extremes(handle, G), expected)) > 1e-4


def test_extremes_of_degenerate_segments(native):
    """Segments whose acceleration vanishes (all waypoints equal), or is flat to rounding (a straight line
    at constant speed): the ends and g only, as the Python."""
    for text in ("0 1 1 1; 1 1 1 1; 2 1 1 1; 3 1 1 1", "; ".join(f"{i} {i} 0 0" for i in range(40))):
        python, _ = python_reference("waypoints", DEFAULT, text)
        with native.reference("waypoints", DEFAULT, text) as handle:
            c = native.acceleration_extremes(handle, G)
            p = python.acceleration_norm_extremes(G)
            assert max(map(_relative, c, p)) <= TOLERANCE_EXTREMES_SHIPPED, (c, p)
            v = native.velocity_max(handle)
            assert abs(v - python.velocity_norm_max()) <= 1e-9 * max(1.0, v)


# ---------------------------------------------------------------------------------------------
# Messages


def _both(native, kind, numbers=DEFAULT, waypoints=None):
    handle, c = native.new(kind, numbers, waypoints)
    if handle:
        native.lib.qc_reference_free(handle)
        c = None
    return c, python_reference(kind, numbers, waypoints)[1]


NAN, INF = float("nan"), float("inf")
BAD_PARAMETERS = [
    ("Circle", DEFAULT), ("hélix", DEFAULT), ("a'b", DEFAULT), ('a"b', DEFAULT), ("a'\"b\\", DEFAULT),
    ("\x01\t\u2028\U0001F600\u200b\ue000\U0010FFFF", DEFAULT), (None, DEFAULT), ("", DEFAULT),
    ("hover", (NAN, 0, 0, 1, 1, 1, 1, 1)), ("hover", (0, INF, 0, 1, 1, 1, 1, 1)), ("hover", (0, 0, -INF, 1, 1, 1, 1, 1)),
    ("hover", (0, 0, 0, NAN, -1, NAN, NAN, 1)), ("hover", (0, 0, 0, NAN, 1, 1, 0, INF)),
    ("circle", (0, 0, 0, 0.0, 1, 1, 1, 1)), ("circle", (0, 0, 0, -0.0, 1, 1, 1, 1)), ("circle", (0, 0, 0, -2, 1, 1, 1, 1)),
    ("figure8", (0, 0, 0, 1, -1e-300, 1, 1, 1)), ("figure8", (0, 0, 0, 1, INF, 1, 1, 1)),
    ("helix", (0, 0, 0, 1, 1, NAN, 1, 1)), ("circle", (0, 0, 0, 1, 1, NAN, 1, 1)), ("helix", (0, 0, 0, 1, 0, NAN, 1, 1)),
]


@pytest.mark.parametrize("kind, numbers", BAD_PARAMETERS)
def test_parameter_messages_identical(native, kind, numbers):
    c, python = _both(native, kind, numbers)
    assert c == python


def _rows(n, fmt="{i} 0 0 0"):
    return "; ".join(fmt.format(i=i) for i in range(n))


BAD_WAYPOINTS = [
    None, "", " ", ";;\n ,;", ",", ", ,", "0 0 0 1", "0 0 0 1; 1 1 1", "0 0 0 1; 1 1 1 1 1", "0 0 0 1 2 3",
    "0 0 0 1 2 3 4; 1 1 1 1", "a b c d; 1 2 3 4", "0 nan 0 1; 1 2 3 4", "0 0 0 1; 1e400 0 0 1",
    "0 0 0 1 -inf; 1 0 0 1 0", "1 0 0 0; 1 0 0 0", "-0 0 0 0; 0 0 0 0", "2 0 0 0; 1 0 0 0", "0 0 0 0; -1e-300 0 0 0",
    ", 0 0 0 1; 1 2 3 4", "0 0 0 1 ,\t,; 1 2 3 4", "0\u30000\u00850 1; 1_0 2 3 4; 2__0 1 1 1",
    "\u0661 0 0 1; 2 0 0 \uff11; 3 0 0 x\u200b", "0 0 0 1; 1 2 3 '4'", "0 0 0 1; 1 2 3 \\4", "0 0 0 1; 1 2 3 4\x7f",
    "0 0 0 1; 1 2 3 0x10", "0 0 0 1; 1 2 3 1e", "0 0 0 1; 1 2 3 1e+", "0 0 0 1; 1 2 3 .", "0 0 0 1; 1 2 3 +",
    "0 0 0 1; 1 2 3 Infinity", "0 0 0 1; 1 2 3 -iNfInItY", "0 0 0 1; 1 2 3 infinit", "0 0 0 1; 1 2 3 nan(1)",
    "0 0 0 1; 1 2 3 1.5.2", "0 0 0 1;1 2 3 4\r5", "0 0 0 1; 1 2 3 \ue000", "0 0 0 1; 1e-400 2 3 4",
    "0 0 0 1; 5e-324 2 3 4; 1e-5 1 1 1; 1e16 2 2 2 ; 1e16 3 3 3", "0 0 0 1; 1 _1 1 1", "0 0 0 1; 1 1_ 1 1",
    "0 0 0 1; 1 1._5 1 1", "0 0 0 1; 1 1_.5 1 1", "0 0 0 1; 1 1e_5 1 1", "0 0 0 1; 1 1e1_0 1 1",
    "0 0 0 1; 1 \U0001D7D9 1 1; 2 \U0001D7D9\u0660 2 2; 3 a\U0001F600 3 3", "0 0 0 1 0; 1 1 1 1 \u00a0",
    "0 0 0 1; 1 1 1 1; 2 \x0b\x0c\x1c\x1d\x1e\x1f 1 1 1", "0 0 0 1\u2029 1 1 1 1", "0\u200a0\u20090\u20081",
    "0 0 0 1; 1 1 1 \"'x", "0 0 0 1; 1 1 1 \t'\"\\x", _rows(10001), _rows(10000, "{i} 0 0 0 a") + "; x",
    ";" * 20000, _rows(3) + ";" + "1" * 5000,
    # minimum-snap systems the Python cannot solve
    "0 0 0 0; 1e-300 1 1 1; 1 2 2 2", "0 0 0 0; 1e-200 1 1 1; 1 2 2 2; 2 0 0 0", "-1e308 0 0 0; 1e308 1 1 1",
    "-1e308 0 0 0; 0 1 1 1; 1e308 2 2 2", "0 0 0 0; 1e-320 1 1 1; 1 2 2 2", "0 0 0 0; 1 1e300 1 1; 2 -1e300 2 2; 3 1e300 1 1",
]


@pytest.mark.parametrize("waypoints", BAD_WAYPOINTS, ids=range(len(BAD_WAYPOINTS)))
def test_waypoint_messages_identical(native, waypoints):
    c, python = _both(native, "waypoints", DEFAULT, waypoints)
    assert c == python


# segments 1 ms and 1000 s long side by side (closer than 1 ms is refused as a waypoint set)
@pytest.mark.parametrize("waypoints", ["0 0 0 0; 0.001 1 1 1; 1000 2 2 2; 2000 0 0 0",
                                       "0 0 0 0; 0.001 1e5 1 1; 1e6 2 2 2; 2e6 0 0 0"])
def test_badly_conditioned_message_differs_only_in_the_computed_end(native, waypoints):
    c, python = _both(native, "waypoints", DEFAULT, waypoints)
    assert python is not None and c is not None
    head = python.split(" ends at ")[0]
    assert c.split(" ends at ")[0] == head
    assert c.split(", not at ")[1] == python.split(", not at ")[1]


FUZZ_PIECES = np.array(["0", "1", "-2.5", "1e3", "1E-3", ".5", "5.", "1_000", "1__0", "_1", "1_", "nan", "-inf", "Infinity",
               "infinit", "0x1", "1e", "1e+", "+", "-", "", "\u0661\u0662", "\uff13", "\U0001D7D9", "a", "'", '"', "\\",
               "\u200b", "\ue000", "\U0001F600", "\x7f", "\x01", "\t", "\r", "\x0b", "\x1c", "\x85", "\u2028", "\u3000",
               ",", ";", "\n", " ", "  ", ", ,", "1e400", "-0", "0.1", "3", "7.25", "é", "\u0300"], dtype=object)
SEPARATORS = np.array([" ", ",", "\t", " , ", "\u3000", "\x85"], dtype=object)
ROW_SEPARATORS = np.array([";", "\n", " ; ", ";;"], dtype=object)


def _fuzz_text(rng):
    if rng.random() < 0.5:  # rows that parse, but for one spoiled piece, an order of times, or a column count
        rows = []
        ncol = int(rng.choice([4, 5]))
        for i in range(int(rng.integers(1, 8))):
            cols = [repr(float(i + rng.integers(-1, 2) * (rng.random() < 0.2)))] + \
                   [repr(float(x)) for x in rng.normal(0, 2, ncol - 1 + (rng.random() < 0.05))]
            if rng.random() < 0.15:
                cols[int(rng.integers(len(cols)))] = str(rng.choice(FUZZ_PIECES))
            separators = list(rng.choice(SEPARATORS, len(cols)))
            rows.append("".join(c + s for c, s in zip(cols, separators)).strip())
        return str(rng.choice(ROW_SEPARATORS)).join(rows)
    return "".join(rng.choice(FUZZ_PIECES, int(rng.integers(0, 40))))


def test_waypoint_messages_identical_fuzz(native):
    """1500 random texts, of pieces that are numbers, near-numbers and every kind of separator and oddity."""
    rng = np.random.default_rng(4)
    accepted = 0
    for _ in range(1500):
        text = _fuzz_text(rng)
        c, python = _both(native, "waypoints", DEFAULT, text)
        assert c == python, text
        accepted += python is None
    assert 50 < accepted < 1450  # both outcomes well represented


def test_invalid_utf8_is_refused(native):
    """Not a Python str at all (the Python FMU refuses such bytes when they are set): a message naming the byte."""
    for raw, byte in [(b"0 0 0 1; 1 1 1 \xff", 16), (b"\xc0\x80", 1), (b"0 \xed\xa0\x80", 3), (b"0 \xf4\x90\x80\x80", 3),
                      (b"0 0 0 1; \xe2\x82", 10)]:
        handle, message = native.new("waypoints", DEFAULT, raw)
        assert not handle
        assert message == f"waypoints: byte {byte} of the text is not valid UTF-8"
    handle, message = native.new(b"circl\xe9", DEFAULT)
    assert not handle and message == "trajectory: byte 6 of the text is not valid UTF-8"


def test_the_longest_texts(native):
    """10,000 rows of 40 characters (the FMU's 400,000-character limit) are read as the Python reads them;
    one row more is refused with the Python's message."""
    rng = np.random.default_rng(5)
    times = np.cumsum(rng.uniform(0.5, 1.5, 10000))
    rows = [f"{t:.4f} {x:+.3f} {y:+.3f} {z:+.3f}" for t, (x, y, z) in zip(times, rng.normal(0, 1, (10000, 3)))]
    text = "; ".join(row.ljust(38) for row in rows)
    assert len(text) <= 400_000
    parsed_times, positions, _ = references.parse_waypoints(text)
    with native.reference("waypoints", DEFAULT, text) as handle:
        # at its waypoint times the reference is exactly at the waypoints
        at = native.samples(handle, parsed_times)
        assert np.array_equal(at[:, :3], np.array(positions))
        assert native.time_span(handle) == (parsed_times[0], parsed_times[-1])
    c, python = _both(native, "waypoints", DEFAULT, text + "; 1e9 0 0 0")
    assert c == python == "waypoints: waypoints: 10001 rows, more than 10000"


# ---------------------------------------------------------------------------------------------
# The Python behaviours the C reproduces


def _random_doubles(rng, n):
    bits = rng.integers(0, 2 ** 64, n, dtype=np.uint64)
    values = bits.view(np.float64)
    specials = [0.0, -0.0, 1.0, 0.1, 1e16, 1e15, 1e-4, 1e-5, 9999999999999998.0, 5e-324, 2.2250738585072014e-308,
                1.7976931348623157e308, 123456789012345678.0, 0.30000000000000004, 2.0 ** 60, 2.0 ** -1022,
                float("inf"), -float("inf"), float("nan")]
    powers = [2.0 ** e for e in range(-1074, 1024)]
    decimals = list(np.round(rng.uniform(-1000, 1000, 2000), int(rng.integers(0, 8))))
    return np.concatenate([values, specials, powers, np.negative(powers[::7]), decimals])


def test_float_repr_is_pythons(native):
    values = _random_doubles(np.random.default_rng(6), 30_000)
    assert native.float_reprs(values) == [repr(float(v)) for v in values]


FLOAT_TEXTS = ["1", "-1", "+1", "1.", ".1", ".", "-.5e-3", "1e5", "1E+05", "1e", "1e+", "e5", "1_000.000_1", "1__0",
               "_1", "1_", "1_e5", "1e_5", "1e5_0", "0x10", "inf", "-Infinity", "INFINITY", "infinit", "nan", "-NaN",
               "nan1", "in", "++1", "1-", "١٢٣.٤", "\uff11\uff12", "\U0001D7D9\U0001D7CE", "1\u00a0", "\u00a02", "1 2",
               "", " ", "00012", "1e400", "-1e400", "1e-400", "2.4703282292062327e-324", "2.4703282292062328e-324",
               "9007199254740993", "1" * 400 + "e-400", "0." + "0" * 500 + "1e500", "1e99999999999999999999",
               "0e99999999999999999999", "\x00", "1\x00"]


def test_float_parsing_is_pythons(native):
    rng = np.random.default_rng(7)
    texts = FLOAT_TEXTS + [repr(float(v)) for v in _random_doubles(rng, 5000)]
    texts += ["".join(rng.choice(list("0123456789._eE+-naifINF"), int(rng.integers(1, 8)))) for _ in range(5000)]
    for text in texts:
        try:
            expected = float(text)
        except ValueError:
            expected = None
        got = native.python_float(text) if "\x00" not in text else None
        if expected is None or got is None:
            assert got is None and expected is None, text
        else:
            assert struct.pack("<d", got) == struct.pack("<d", expected) or (math.isnan(got) and math.isnan(expected)), text


def test_str_repr_is_pythons(native):
    rng = np.random.default_rng(8)
    alphabet = [chr(c) for c in range(1, 0x100)] + [chr(int(c)) for c in rng.integers(0x100, 0x110000, 4000)
                                                      if not 0xD800 <= c <= 0xDFFF]
    alphabet = np.array(alphabet, dtype=object)
    for _ in range(3000):
        text = "".join(rng.choice(alphabet, int(rng.integers(0, 12))))
        assert native.str_repr(text) == repr(text), text


def test_hypot_is_cpythons(native):
    """Bit for bit math.hypot, over every exponent range (subnormal, huge, zero, inf, nan)."""
    rng = np.random.default_rng(9)
    n = 200_000
    with np.errstate(over="ignore"):
        x = rng.normal(size=n) * 10.0 ** rng.uniform(-320, 308, n)
        y = rng.normal(size=n) * 10.0 ** rng.uniform(-320, 308, n)
        y[: n // 4] = x[: n // 4] * rng.uniform(0.0, 2.0, n // 4)  # comparable sizes: where the rounding matters
    extra = np.array([0.0, -0.0, np.inf, -np.inf, np.nan, 5e-324, 1.7976931348623157e308])
    x, y = np.concatenate([x, np.repeat(extra, 7)]), np.concatenate([y, np.tile(extra, 7)])
    got = native.hypot(x, y)
    expected = np.array([math.hypot(a, b) for a, b in zip(x, y)])
    assert np.array_equal(got, expected, equal_nan=True)


@pytest.mark.slow
def test_numbers_do_not_depend_on_the_c_locale(native, tmp_path):
    """A host may set a locale whose decimal point is a comma (an FMU is a library in someone's process):
    the C neither prints nor reads a radix character, so repr, float() and the messages are unchanged."""
    import locale
    import shutil

    if shutil.which("localedef") is None or not os.path.exists("/usr/share/i18n/locales/de_DE"):
        pytest.skip("no localedef or no de_DE locale source to build a comma-decimal locale")
    subprocess.run(["localedef", "-i", "de_DE", "-f", "UTF-8", str(tmp_path / "de_DE.UTF-8")], check=True,
                   capture_output=True)
    saved_path, saved = os.environ.get("LOCPATH"), locale.setlocale(locale.LC_NUMERIC)
    os.environ["LOCPATH"] = str(tmp_path)
    try:
        locale.setlocale(locale.LC_NUMERIC, "de_DE.UTF-8")
        assert locale.localeconv()["decimal_point"] == ","
        values = _random_doubles(np.random.default_rng(11), 2000)
        assert native.float_reprs(values) == [repr(float(v)) for v in values]
        assert [native.python_float(t) for t in ("1.5", "1,5", "-2.5e-3")] == [1.5, None, -0.0025]
        for text in BAD_WAYPOINTS[:40]:
            c, python = _both(native, "waypoints", DEFAULT, text)
            assert c == python
    finally:
        locale.setlocale(locale.LC_NUMERIC, saved)
        if saved_path is None:
            os.environ.pop("LOCPATH", None)
        else:
            os.environ["LOCPATH"] = saved_path


def test_unicode_tables_are_this_pythons(native):
    version = native.lib.qc_test_unicode_version().decode()
    if version != unicodedata.unidata_version:
        pytest.skip(f"the tables are Unicode {version}'s, this Python has {unicodedata.unidata_version}")
    space, printable, decimal = native.unicode_classes()
    characters = [chr(c) for c in range(0x110000)]
    assert np.array_equal(space, [c.isspace() for c in characters])
    assert np.array_equal(printable, [c.isprintable() for c in characters])
    assert np.array_equal(decimal, [unicodedata.decimal(c, -1) for c in characters])


# ---------------------------------------------------------------------------------------------
# Bad calls


def _driver_record(kind, numbers, waypoints):
    def field(value):
        return b"\x01" if value is None else (value if isinstance(value, bytes) else value.encode())
    return b"\x1f".join([field(kind), " ".join(repr(float(x)) for x in numbers).encode(), field(waypoints)]) + b"\x1e"


@pytest.mark.slow
@pytest.mark.release  # a build variant of its own
def test_no_leak_or_bad_access_under_the_sanitizers(tmp_path):
    """Every case of this module's corpora through new / sample / extremes / free in a C program built with
    the address and undefined-behaviour sanitizers: no leak (on failed constructions too), no bad access."""
    driver = tmp_path / "driver"
    cc = compiler()
    here = os.path.dirname(__file__)
    native_dir = os.path.join(here, "..", "..", "fmu_controller", "native")
    # the reference module's sources (the driver calls nothing else; the controller's need the generated table)
    sources = sorted(os.path.join(native_dir, f) for f in REFERENCE_SOURCES if "test" not in f)
    build_sanitized = subprocess.run([cc, *STRICT_FLAGS, *SANITIZE_FLAGS, "-O1", "-g", "-I", native_dir, "-o",
                                      str(driver), os.path.join(here, "qc_reference_driver.c"), *sources, "-lm"],
                                     capture_output=True, text=True)
    if build_sanitized.returncode != 0:
        pytest.skip(f"cannot build with the sanitizers here: {build_sanitized.stderr[-300:]}")
    rng = np.random.default_rng(10)
    records = [_driver_record(kind, numbers, None) for kind, numbers in BAD_PARAMETERS]
    records += [_driver_record(kind, DEFAULT, None) for kind in ("hover", "circle", "figure8", "helix")]
    records += [_driver_record("waypoints", DEFAULT, text) for text in BAD_WAYPOINTS]
    records += [_driver_record("waypoints", DEFAULT, _fuzz_text(rng)) for _ in range(300)]
    records += [_driver_record("waypoints", DEFAULT, text) for text, _ in WAYPOINT_CASES[:10]]
    records += [_driver_record("waypoints", DEFAULT, b"0 0 0 1; 1 1 1 \xff"), _driver_record(b"\xe9", DEFAULT, None)]
    cases = tmp_path / "cases"
    cases.write_bytes(b"".join(records))
    env = dict(os.environ, ASAN_OPTIONS="detect_leaks=1:abort_on_error=0",
               UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1")
    env.pop("LD_PRELOAD", None)
    result = subprocess.run([str(driver), str(cases)], capture_output=True, text=True, env=env, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    assert result.stdout.strip() == f"{len(records)} cases"
    # Every allocation of every construction failing in turn: a NULL with a message each time, no leak.
    failing = tmp_path / "failing"
    objects = []
    for source in sources:
        objects.append(str(tmp_path / (os.path.basename(source) + ".o")))
        subprocess.run([cc, *STRICT_FLAGS, *SANITIZE_FLAGS, "-O1", "-g", "-include",
                        os.path.join(here, "failing_malloc.h"), "-c", source, "-o", objects[-1]], check=True)
    subprocess.run([cc, *STRICT_FLAGS, *SANITIZE_FLAGS, "-O1", "-g", "-I", native_dir, "-o", str(failing),
                    os.path.join(here, "qc_reference_driver.c"), *objects, "-lm"], check=True)
    few = tmp_path / "few"
    few.write_bytes(b"".join(records[:: max(1, len(records) // 60)]))
    result = subprocess.run([str(failing), "--fail-allocations", str(few)], capture_output=True, text=True, env=env,
                            timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    print(result.stdout.strip())
    count, failures = (int(word) for word in re.findall(r"\d+", result.stdout))
    assert count >= 50 and failures > count, result.stdout


class Sample(ctypes.Structure):
    _fields_ = [("values", ctypes.c_double * 18)]


def test_null_pointers_and_short_buffers(native):
    lib = native.lib
    buffer = ctypes.create_string_buffer(64)
    assert not lib.qc_reference_new(None, buffer, 64)
    assert buffer.value == b"qc_reference_new: params is NULL"
    assert not lib.qc_reference_new(None, None, 0)
    lib.qc_reference_free(None)
    # a message cut to the buffer, NUL-terminated, never inside a UTF-8 character
    kind = "\u00e9" * 30  # 2 bytes each in UTF-8
    full = _both(native, kind)[0].encode()
    for size in range(1, len(full) + 3):
        handle, message = native.new(kind, message_size=size)  # decoding it proves it valid UTF-8
        assert not handle
        data = message.encode()
        assert full.startswith(data)
        assert min(len(full), size - 1) - 1 <= len(data) <= size - 1
    handle, message = native.new("circle", message_size=0)
    assert handle and message == ""
    sample = Sample()
    lib.qc_reference_sample(None, 0.0, ctypes.byref(sample))
    assert all(math.isnan(v) for v in sample.values)
    lib.qc_reference_sample(handle, 0.0, None)
    low, high = ctypes.c_double(), ctypes.c_double()
    assert lib.qc_reference_acceleration_norm_extremes(None, G, ctypes.byref(low), ctypes.byref(high)) == 1
    assert lib.qc_reference_acceleration_norm_extremes(handle, G, None, ctypes.byref(high)) == -1
    assert lib.qc_reference_acceleration_norm_extremes(handle, NAN, ctypes.byref(low), ctypes.byref(high)) == 1
    assert math.isnan(low.value) and math.isnan(high.value)
    assert lib.qc_reference_velocity_norm_max(None) == -1.0
    lib.qc_reference_time_span(handle, None, None)
    lib.qc_reference_free(handle)


def test_sample_at_non_finite_times_is_the_pythons(native):
    text, _ = WAYPOINT_CASES[0]
    python, _ = python_reference("waypoints", DEFAULT, text)
    with native.reference("waypoints", DEFAULT, text) as handle:
        for t in (INF, -INF, NAN):
            assert np.array_equal(native.samples(handle, [t]), python_samples(python, [t]), equal_nan=True)
    python, _ = python_reference("hover", DEFAULT)
    with native.reference("hover", DEFAULT) as handle:
        for t in (INF, -INF, NAN):
            assert np.array_equal(native.samples(handle, [t]), python_samples(python, [t]), equal_nan=True)
    for kind in ("circle", "figure8", "helix"):  # math.cos raises here; the C gives NaN (no crash, no trap)
        python, _ = python_reference(kind, DEFAULT)
        with native.reference(kind, DEFAULT) as handle:
            for t in (INF, -INF):
                with pytest.raises(ValueError):
                    python.sample(t)
                assert np.isnan(native.samples(handle, [t])[0, 0])
