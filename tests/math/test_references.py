"""References: derivatives against finite differences, closed forms, minimum snap
(waypoints, continuity up to snap, optimality against an independent KKT solve),
holding outside the span, parameter errors, waypoint text."""

import math

import numpy as np
import pytest

from fmu_controller.errors import ParameterError
from fmu_controller.references import (
    REFERENCE_KINDS,
    Circle,
    FigureEight,
    Helix,
    Hover,
    MinimumSnap,
    ReferenceSample,
    format_waypoints,
    make_reference,
    parse_waypoints,
)

ORDERS = ("position", "velocity", "acceleration", "jerk", "snap")


def _random_waypoints(seed, n, dt_low=0.5, dt_high=3.0, t0=0.0, with_yaw=True):
    rng = np.random.default_rng(seed)
    times = t0 + np.concatenate([[0.0], np.cumsum(rng.uniform(dt_low, dt_high, n - 1))])
    positions = rng.normal(0.0, 2.0, (n, 3))
    yaws = rng.normal(0.0, 1.5, n) if with_yaw else None
    return times.tolist(), positions.tolist(), None if yaws is None else yaws.tolist()


def _minsnap(seed, n, **kw):
    times, positions, yaws = _random_waypoints(seed, n, **kw)
    return MinimumSnap(times, positions, yaws)


REFERENCES = {
    "hover": Hover((0.3, -1.0, 2.0), yaw=0.4, yaw_rate=-0.3),
    "circle": Circle((1.0, 2.0, 1.5), 2.0, 7.0, yaw=0.2, yaw_rate=0.5),
    "figure8": FigureEight((0.0, -1.0, 1.0), 3.0, 12.0, yaw=-1.0, yaw_rate=0.1),
    "helix": Helix((0.5, 0.5, 0.2), 1.5, 6.0, -0.3, yaw=0.0, yaw_rate=1.0),
    "waypoints": _minsnap(3, 6),
    "waypoints_uneven": _minsnap(4, 8, dt_low=0.2, dt_high=5.0, t0=-3.0),
    "waypoints_no_yaw": _minsnap(5, 4, with_yaw=False),
    "waypoints_two": MinimumSnap([1.0, 4.0], [(0, 0, 1), (2, -1, 3)], [0.0, 2.0]),
}


def _test_times(ref):
    """Times over and around the span, the waypoint times themselves and points next to them."""
    a, b = ref.time_span()
    length = max(b - a, 1.0)
    ts = list(np.linspace(a - 0.3 * length, b + 0.3 * length, 301))
    if isinstance(ref, MinimumSnap):
        for tk in ref.times:
            ts += [tk, tk - 1e-3, tk + 1e-3, tk - 3e-6, tk + 3e-6]
    rng = np.random.default_rng(11)
    ts += list(rng.uniform(a - length, b + length, 50))
    return [float(t) for t in ts]


def _scales(ref):
    """Per order n (0..4): the largest |component| of the n-th derivative (dense samples)."""
    a, b = ref.time_span()
    grid = np.linspace(a - 1.0, b + 1.0, 4001)
    out = []
    for name in ORDERS:
        out.append(max(max(abs(c) for c in getattr(ref.sample(t), name)) for t in grid))
    yaw_scale = [max(abs(ref.sample(t)[5 + k]) for t in grid) for k in range(3)]
    return out, yaw_scale


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(REFERENCES))
def test_derivatives_match_central_differences(name):
    """Each derivative against the central difference of the one below, step 2e-5 s.

    Tolerance 2e-6 of the largest value of that derivative. Only where the stencil
    straddles a waypoint (the ends included) is snap compared loosely (1e-3): jerk is only
    C1 there (the 5th derivative jumps), so its central difference is off by O(h).
    """
    ref = REFERENCES[name]
    scales, yaw_scales = _scales(ref)
    knots = ref.times if isinstance(ref, MinimumSnap) else ()
    h = 2e-5
    for t in _test_times(ref):
        straddles = any(abs(t - k) <= h for k in knots)
        s = ref.sample(t)
        sp = ref.sample(t + h)
        sm = ref.sample(t - h)
        assert isinstance(s, ReferenceSample)
        for n in range(4):
            lower, upper = ORDERS[n], ORDERS[n + 1]
            rtol = 1e-3 if straddles and upper == "snap" else 2e-6
            tol = rtol * scales[n + 1] + 1e-9 * scales[n] + 1e-12
            for axis in range(3):
                fd = (getattr(sp, lower)[axis] - getattr(sm, lower)[axis]) / (2 * h)
                assert getattr(s, upper)[axis] == pytest.approx(fd, abs=tol), (name, t, upper, axis)
        for k in range(2):
            fd = (sp[5 + k] - sm[5 + k]) / (2 * h)
            tol = 2e-6 * yaw_scales[k + 1] + 1e-9 * yaw_scales[k] + 1e-12
            assert s[6 + k] == pytest.approx(fd, abs=tol), (name, t, "yaw", k)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["waypoints", "waypoints_uneven", "waypoints_no_yaw", "waypoints_two"])
def test_minimum_snap_derivatives_integrate_across_waypoints(name):
    """X⁽ⁿ⁾(b) − X⁽ⁿ⁾(a) = ∫ₐᵇ X⁽ⁿ⁺¹⁾ dt over intervals across waypoints and past the ends,
    by Gauss-Legendre split at the waypoints (exact for the pieces): this checks snap across
    waypoints tightly (1e-9), where a central difference cannot."""
    ref = REFERENCES[name]
    scales, yaw_scales = _scales(ref)
    nodes, weights = np.polynomial.legendre.leggauss(8)
    t0, t1 = ref.time_span()
    rng = np.random.default_rng(21)
    intervals = [(t0 - 1.0, t1 + 1.0)] + [tuple(sorted(rng.uniform(t0 - 1.0, t1 + 1.0, 2))) for _ in range(20)]
    for a, b in intervals:
        cuts = [a] + [k for k in ref.times if a < k < b] + [b]
        acc = {n: [0.0, 0.0, 0.0] for n in range(1, 5)}
        yaw_acc = [0.0, 0.0]
        for lo, hi in zip(cuts[:-1], cuts[1:]):
            for x, w in zip(nodes, weights):
                s = ref.sample(0.5 * (lo + hi) + 0.5 * (hi - lo) * x)
                for n in range(1, 5):
                    for axis in range(3):
                        acc[n][axis] += 0.5 * (hi - lo) * w * s[n][axis]
                for k in range(2):
                    yaw_acc[k] += 0.5 * (hi - lo) * w * s[6 + k]
        sa, sb = ref.sample(a), ref.sample(b)
        for n in range(1, 5):
            for axis in range(3):
                tol = 1e-9 * (scales[n - 1] + scales[n] * (b - a)) + 1e-12
                assert sb[n - 1][axis] - sa[n - 1][axis] == pytest.approx(acc[n][axis], abs=tol), (a, b, n, axis)
        for k in range(2):
            tol = 1e-9 * (yaw_scales[k] + yaw_scales[k + 1] * (b - a)) + 1e-12
            assert sb[5 + k] - sa[5 + k] == pytest.approx(yaw_acc[k], abs=tol), (a, b, "yaw", k)


def test_finite_difference_check_detects_a_wrong_derivative():
    """The check above must be able to fail: a reference whose snap is off by 1 % is caught."""

    class Wrong(Circle):
        def sample(self, t):
            s = super().sample(t)
            return s._replace(snap=tuple(1.01 * c for c in s.snap))

    ref = Wrong((0, 0, 1), 2.0, 7.0)
    h = 1e-6
    t = 1.3
    fd = (ref.sample(t + h).jerk[0] - ref.sample(t - h).jerk[0]) / (2 * h)
    scale = 2.0 * (2 * math.pi / 7.0) ** 4
    assert abs(ref.sample(t).snap[0] - fd) > 1e-5 * scale


# --- closed forms ------------------------------------------------------------------------------


def test_hover_is_fixed():
    ref = Hover((1.0, 2.0, 3.0), yaw=0.5, yaw_rate=0.25)
    for t in (-5.0, 0.0, 2.0, 1e4):
        s = ref.sample(t)
        assert s.position == (1.0, 2.0, 3.0)
        assert s.velocity == s.acceleration == s.jerk == s.snap == (0.0, 0.0, 0.0)
        assert s.yaw == pytest.approx(0.5 + 0.25 * t)
        assert (s.yaw_rate, s.yaw_acceleration) == (0.25, 0.0)
    assert ref.time_span() == (0.0, 0.0)
    assert Hover().sample(0.0).position == (0.0, 0.0, 1.0)


def test_circle_closed_form():
    c = (1.0, -2.0, 1.5)
    r, period = 2.5, 8.0
    ref = Circle(c, r, period, yaw=0.3, yaw_rate=0.1)
    w = 2 * math.pi / period
    assert ref.sample(0.0).position == pytest.approx((c[0] + r, c[1], c[2]), abs=1e-12)
    # counter-clockwise: a quarter period later at +y
    assert ref.sample(period / 4).position == pytest.approx((c[0], c[1] + r, c[2]), abs=1e-12)
    assert ref.sample(period).position == pytest.approx(ref.sample(0.0).position, abs=1e-12)
    for t in np.linspace(-3.0, 20.0, 97):
        s = ref.sample(t)
        dx, dy = s.position[0] - c[0], s.position[1] - c[1]
        assert math.hypot(dx, dy) == pytest.approx(r, rel=1e-12)
        assert s.position[2] == c[2]
        assert math.hypot(*s.velocity[:2]) == pytest.approx(r * w, rel=1e-12)
        assert math.hypot(*s.acceleration[:2]) == pytest.approx(r * w * w, rel=1e-12)
        # centripetal acceleration points at the center
        assert s.acceleration[0] == pytest.approx(-w * w * dx, abs=1e-12)
        assert s.acceleration[1] == pytest.approx(-w * w * dy, abs=1e-12)
        assert dx * s.velocity[1] - dy * s.velocity[0] > 0  # counter-clockwise
        assert s.velocity[2] == s.acceleration[2] == s.jerk[2] == s.snap[2] == 0.0
        assert s.yaw == pytest.approx(0.3 + 0.1 * t) and s.yaw_rate == 0.1 and s.yaw_acceleration == 0.0
    assert ref.time_span() == (0.0, period)


def test_figure_eight_closed_form():
    c = (0.5, 1.0, 2.0)
    a, period = 3.0, 10.0
    ref = FigureEight(c, a, period)
    w = 2 * math.pi / period
    xs, ys = [], []
    for t in np.linspace(0.0, period, 801):
        s = ref.sample(t)
        x, y = s.position[0] - c[0], s.position[1] - c[1]
        assert x == pytest.approx(a * math.sin(w * t), abs=1e-12)
        assert y == pytest.approx(0.5 * a * math.sin(2 * w * t), abs=1e-12)
        assert s.position[2] == c[2]
        # lemniscate of Gerono: x⁴ = a²(x² − y²)
        assert x**4 == pytest.approx(a * a * (x * x - y * y), abs=1e-10 * a**4)
        xs.append(x)
        ys.append(y)
    assert max(xs) == pytest.approx(a, rel=1e-5) and min(xs) == pytest.approx(-a, rel=1e-5)
    assert max(ys) == pytest.approx(a / 2, rel=1e-5) and min(ys) == pytest.approx(-a / 2, rel=1e-5)
    s0 = ref.sample(0.0)
    assert s0.position == pytest.approx(c, abs=1e-12)
    assert s0.velocity == pytest.approx((a * w, a * w, 0.0), rel=1e-12)
    assert ref.sample(period / 2).position == pytest.approx(c, abs=1e-12)
    assert ref.time_span() == (0.0, period)


def test_helix_climbs():
    c = (0.0, 0.0, 1.0)
    ref = Helix(c, 1.2, 5.0, 0.4)
    circle = Circle(c, 1.2, 5.0)
    for t in np.linspace(-2.0, 15.0, 69):
        s, sc = ref.sample(t), circle.sample(t)
        assert s.position[:2] == pytest.approx(sc.position[:2], abs=1e-12)
        assert s.position[2] == pytest.approx(1.0 + 0.4 * t, abs=1e-12)
        assert s.velocity == pytest.approx((sc.velocity[0], sc.velocity[1], 0.4), abs=1e-12)
        assert s.acceleration == sc.acceleration and s.jerk == sc.jerk and s.snap == sc.snap
    # one period later: same horizontal point, climb_rate·period higher
    p0, p1 = ref.sample(0.7).position, ref.sample(5.7).position
    assert p1 == pytest.approx((p0[0], p0[1], p0[2] + 2.0), abs=1e-12)
    assert ref.time_span() == (0.0, 5.0)
    assert Helix(c, 1.0, 4.0, -0.5).sample(2.0).position[2] == pytest.approx(0.0)


# --- minimum snap ------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["waypoints", "waypoints_uneven", "waypoints_no_yaw", "waypoints_two"])
def test_minimum_snap_passes_waypoints_at_their_times(name):
    ref = REFERENCES[name]
    for i, t in enumerate(ref.times):
        s = ref.sample(t)
        assert s.position == pytest.approx(ref.positions[i], abs=1e-9)
        assert s.yaw == pytest.approx(0.0 if ref.yaws is None else ref.yaws[i], abs=1e-9)
        # and from the left, the end of the previous segment
        left = ref.sample(math.nextafter(t, -math.inf))
        if i > 0:
            assert left.position == pytest.approx(ref.positions[i], abs=1e-9)
    assert ref.time_span() == (ref.times[0], ref.times[-1])


@pytest.mark.slow
@pytest.mark.parametrize("name", ["waypoints", "waypoints_uneven", "waypoints_no_yaw", "waypoints_two"])
def test_minimum_snap_is_continuous_up_to_snap(name):
    """Left and right limits agree at every waypoint, the two ends included (rest there)."""
    ref = REFERENCES[name]
    scales, yaw_scales = _scales(ref)
    for t in ref.times:
        left = ref.sample(math.nextafter(t, -math.inf))
        right = ref.sample(t)
        for n, order in enumerate(ORDERS):
            assert getattr(left, order) == pytest.approx(getattr(right, order), abs=1e-9 * scales[n] + 1e-12), (
                t,
                order,
            )
        for k in range(3):
            assert left[5 + k] == pytest.approx(right[5 + k], abs=1e-9 * yaw_scales[k] + 1e-12), (t, k)
    # the trajectory actually moves between waypoints, so the limits above are not trivially 0
    assert scales[1] > 0.1 and scales[4] > 0.1


def test_minimum_snap_holds_outside_its_span():
    ref = REFERENCES["waypoints_uneven"]
    t0, t1 = ref.time_span()
    for t in (t0 - 100.0, t0 - 1.0, math.nextafter(t0, -math.inf), -math.inf):
        s = ref.sample(t)
        assert s.position == tuple(ref.positions[0])
        assert s.velocity == s.acceleration == s.jerk == s.snap == (0.0, 0.0, 0.0)
        assert (s.yaw, s.yaw_rate, s.yaw_acceleration) == (ref.yaws[0], 0.0, 0.0)
    for t in (t1, t1 + 1e-9, t1 + 3.0, 1e9, math.inf):
        s = ref.sample(t)
        assert s.position == tuple(ref.positions[-1])
        assert s.velocity == s.acceleration == s.jerk == s.snap == (0.0, 0.0, 0.0)
        assert (s.yaw, s.yaw_rate, s.yaw_acceleration) == (ref.yaws[-1], 0.0, 0.0)
    no_yaw = REFERENCES["waypoints_no_yaw"]
    for t in (no_yaw.times[0] - 1.0, 0.5 * (no_yaw.times[0] + no_yaw.times[1]), no_yaw.times[-1] + 1.0):
        assert no_yaw.sample(t)[5:] == (0.0, 0.0, 0.0)


def _kkt_minimum_snap(times, values):
    """Independent reference solution: the full QP in raw coefficients (real local time),
    all constraints explicit, solved through its KKT system."""
    t = np.asarray(times, dtype=float)
    k_seg, nc = len(t) - 1, 10
    nv = k_seg * nc
    q = np.zeros((nv, nv))
    for i in range(k_seg):
        T = t[i + 1] - t[i]
        for j in range(4, nc):
            for k in range(4, nc):
                q[i * nc + j, i * nc + k] = math.perm(j, 4) * math.perm(k, 4) * T ** (j + k - 7) / (j + k - 7)

    def row(n, s):
        r = np.zeros(nc)
        for k in range(n, nc):
            r[k] = math.perm(k, n) * s ** (k - n)
        return r

    a_rows, b = [], []

    def constrain(parts, value):
        r = np.zeros(nv)
        for seg, coeffs in parts:
            r[seg * nc : (seg + 1) * nc] += coeffs
        a_rows.append(r)
        b.append(value)

    last = t[-1] - t[-2]
    for n in range(5):
        constrain([(0, row(n, 0.0))], values[0] if n == 0 else 0.0)
        constrain([(k_seg - 1, row(n, last))], values[-1] if n == 0 else 0.0)
    for i in range(1, k_seg):
        T = t[i] - t[i - 1]
        constrain([(i - 1, row(0, T))], values[i])
        constrain([(i, row(0, 0.0))], values[i])
        for n in range(1, 5):
            constrain([(i - 1, row(n, T)), (i, -row(n, 0.0))], 0.0)
    a = np.array(a_rows)
    kkt = np.block([[2 * q, a.T], [a, np.zeros((len(b), len(b)))]])
    sol = np.linalg.solve(kkt, np.concatenate([np.zeros(nv), b]))
    coef = sol[:nv].reshape(k_seg, nc)
    cost = sol[:nv] @ q @ sol[:nv]

    def position(tt):
        i = int(np.clip(np.searchsorted(t, tt, side="right") - 1, 0, k_seg - 1))
        return float(np.polyval(coef[i][::-1], tt - t[i]))

    return position, cost


def _snap_cost(ref, axis):
    """∫ snap² dt of one axis, by Gauss-Legendre per segment (exact for the degree-10 integrand)."""
    nodes, weights = np.polynomial.legendre.leggauss(8)
    total = 0.0
    for a, b in zip(ref.times[:-1], ref.times[1:]):
        for x, wgt in zip(nodes, weights):
            t = 0.5 * (a + b) + 0.5 * (b - a) * x
            total += 0.5 * (b - a) * wgt * ref.sample(t).snap[axis] ** 2
    return total


def test_minimum_snap_is_the_minimum_snap_solution():
    times, positions, yaws = _random_waypoints(7, 6, dt_low=0.4, dt_high=2.5)
    ref = MinimumSnap(times, positions, yaws)
    pos = np.asarray(positions)
    for axis in range(4):
        values = pos[:, axis] if axis < 3 else np.asarray(yaws)
        expected, cost = _kkt_minimum_snap(times, values)
        for t in np.linspace(times[0], times[-1], 301):
            s = ref.sample(t)
            got = s.position[axis] if axis < 3 else s.yaw
            assert got == pytest.approx(expected(t), abs=1e-8 * np.max(np.abs(values)))
        if axis < 3:
            assert _snap_cost(ref, axis) == pytest.approx(cost, rel=1e-7)


def test_minimum_snap_two_waypoints_is_the_rest_to_rest_polynomial():
    ref = REFERENCES["waypoints_two"]
    # symmetric: halfway in time it is halfway in space, at the largest speed
    mid = ref.sample(2.5)
    assert mid.position == pytest.approx((1.0, -0.5, 2.0), abs=1e-12)
    assert mid.yaw == pytest.approx(1.0, abs=1e-12)
    # degree-9 smoothstep: velocity peak 630/256 · Δ/T
    assert mid.velocity == pytest.approx(tuple(630 / 256 * d / 3.0 for d in (2.0, -1.0, 2.0)), rel=1e-12)
    assert mid.acceleration == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)


def test_minimum_snap_many_uneven_waypoints():
    times, positions, yaws = _random_waypoints(9, 300, dt_low=0.05, dt_high=20.0)
    ref = MinimumSnap(times, positions, yaws)
    for i in range(0, 300, 7):
        assert ref.sample(times[i]).position == pytest.approx(positions[i], abs=1e-9)
        assert ref.sample(times[i]).yaw == pytest.approx(yaws[i], abs=1e-9)


def test_minimum_snap_sample_is_plain_floats():
    s = REFERENCES["waypoints"].sample(1.234)
    for field in s:
        for v in field if isinstance(field, tuple) else (field,):
            assert type(v) is float


# --- parameters --------------------------------------------------------------------------------

BAD = [
    (lambda: Hover((0.0, math.nan, 1.0)), "position[1]"),
    (lambda: Hover((0.0, 1.0)), "position"),
    (lambda: Hover(5.0), "position"),
    (lambda: Hover(yaw=math.inf), "yaw"),
    (lambda: Circle((0, 0, 1), 0.0, 5.0), "radius"),
    (lambda: Circle((0, 0, 1), -1.0, 5.0), "radius"),
    (lambda: Circle((0, 0, 1), 1.0, 0.0), "period"),
    (lambda: Circle((0, 0, math.inf), 1.0, 5.0), "center[2]"),
    (lambda: Circle((0, 0, 1), 1.0, 5.0, yaw_rate=math.nan), "yaw_rate"),
    (lambda: FigureEight((0, 0, 1), -2.0, 5.0), "size"),
    (lambda: FigureEight((0, 0, 1), 2.0, -5.0), "period"),
    (lambda: Helix((0, 0, 1), 1.0, 5.0, math.nan), "climb_rate"),
    (lambda: Helix((0, 0, 1), 1.0, "x", 0.1), "period"),
    (lambda: MinimumSnap([0.0], [(0, 0, 0)]), "times"),
    (lambda: MinimumSnap([], []), "times"),
    (lambda: MinimumSnap([0.0, 1.0, 1.0], [(0, 0, 0)] * 3), "times[2]"),
    (lambda: MinimumSnap([0.0, 2.0, 1.0], [(0, 0, 0)] * 3), "times[2]"),
    (lambda: MinimumSnap([0.0, math.nan], [(0, 0, 0)] * 2), "times[1]"),
    (lambda: MinimumSnap(3.0, [(0, 0, 0)] * 2), "times"),
    (lambda: MinimumSnap([0.0, 1.0], [(0, 0, 0)]), "positions"),
    (lambda: MinimumSnap([0.0, 1.0], [(0, 0, 0), (1, 1)]), "positions[1]"),
    (lambda: MinimumSnap([0.0, 1.0], [(0, 0, 0), (1, 1, math.inf)]), "positions[1][2]"),
    (lambda: MinimumSnap([0.0, 1.0], [(0, 0, 0), (1, 1, 1)], [0.0]), "yaws"),
    (lambda: MinimumSnap([0.0, 1.0], [(0, 0, 0), (1, 1, 1)], [0.0, math.nan]), "yaws[1]"),
    # segment durations so different that the system cannot reproduce the waypoints
    (lambda: MinimumSnap([0.0, 1e-5, 1.0, 2.0, 3.0], [(0, 0, 0), (0.1, 0, 0), (1, 1, 1), (2, 0, 0), (0, 0, 1)]),
     "times"),
    (lambda: MinimumSnap([0.0, 1e-300, 1.0], [(0, 0, 0), (1, 1, 1), (2, 0, 0)]), "times"),
    (lambda: make_reference("circle", size=0.0), "size"),
    (lambda: make_reference("helix", size=-1.0), "size"),
    (lambda: make_reference("figure8", period=0.0), "period"),
    (lambda: make_reference("helix", climb_rate=math.inf), "climb_rate"),
    (lambda: make_reference("hover", center=(0.0, 0.0)), "center"),
    (lambda: make_reference("circle", yaw=math.nan), "yaw"),
    (lambda: make_reference("spiral"), "reference"),
    (lambda: make_reference(None), "reference"),
    (lambda: make_reference("waypoints"), "waypoints"),
    (lambda: make_reference("waypoints", waypoints="0 0 0 1"), "waypoints"),
    (lambda: make_reference("waypoints", waypoints=[(0, 0, 0, 1), (1, 0, 0)]), "waypoints"),
]


@pytest.mark.parametrize("build, name", BAD)
def test_bad_parameters_raise_parameter_error(build, name):
    with pytest.raises(ParameterError) as info:
        build()
    assert info.value.name == name
    assert isinstance(info.value, ValueError)
    assert name.split("[")[0] in str(info.value)


@pytest.mark.parametrize(
    "build, text",
    [
        (lambda: Circle((0, 0, 1), -1.5, 5.0), "radius = -1.5"),
        (lambda: FigureEight((0, 0, 1), 1.0, -2.5), "period = -2.5"),
        (lambda: Hover((0.0, math.nan, 1.0)), "position[1] = nan"),
        (lambda: MinimumSnap([0.0, 2.0, 1.5], [(0, 0, 0)] * 3), "times[2] = 1.5"),
        (lambda: make_reference("circle", size=-0.25), "size = -0.25"),
        (lambda: make_reference("spiral"), "'spiral'"),
    ],
)
def test_parameter_error_messages_name_the_value(build, text):
    with pytest.raises(ParameterError, match=text.replace("[", r"\[").replace("]", r"\]")):
        build()


def test_make_reference_builds_every_kind():
    assert sorted(REFERENCE_KINDS) == ["circle", "figure8", "helix", "hover", "waypoints"]
    c = (1.0, 2.0, 3.0)
    hover = make_reference("hover", center=c, yaw=0.5, yaw_rate=0.1)
    assert isinstance(hover, Hover) and hover.kind == "hover" and hover.position == c
    assert hover.sample(2.0).yaw == pytest.approx(0.7)
    circle = make_reference("circle", center=c, size=2.0, period=4.0)
    assert isinstance(circle, Circle) and circle.kind == "circle" and (circle.radius, circle.period) == (2.0, 4.0)
    fig = make_reference("figure8", center=c, size=2.0, period=4.0)
    assert isinstance(fig, FigureEight) and fig.kind == "figure8" and fig.size == 2.0
    helix = make_reference("helix", center=c, size=2.0, period=4.0, climb_rate=-0.1)
    assert isinstance(helix, Helix) and helix.kind == "helix" and helix.climb_rate == -0.1
    default = make_reference("circle")
    assert (default.center, default.radius, default.period) == ((0.0, 0.0, 1.0), 1.0, 10.0)
    assert make_reference("helix").climb_rate == 0.2
    text = "0 0 0 1; 2 1 0 1.5 ; 5 1 1 2"
    wp = make_reference("waypoints", waypoints=text)
    assert isinstance(wp, MinimumSnap) and wp.kind == "waypoints"
    assert wp.times == (0.0, 2.0, 5.0) and wp.positions[1] == (1.0, 0.0, 1.5) and wp.yaws is None
    rows = make_reference("waypoints", waypoints=[(0, 0, 0, 1, 0.0), (2, 1, 0, 1.5, 1.0), (5, 1, 1, 2, 0.5)])
    assert rows.yaws == (0.0, 1.0, 0.5)
    assert rows.sample(3.3).position == pytest.approx(wp.sample(3.3).position, abs=1e-12)


# --- waypoint text -----------------------------------------------------------------------------


@pytest.mark.parametrize("with_yaw", [False, True])
def test_parse_waypoints_round_trip(with_yaw):
    times, positions, yaws = _random_waypoints(12, 7, with_yaw=with_yaw)
    text = format_waypoints(times, positions, yaws)
    t2, p2, y2 = parse_waypoints(text)
    assert t2 == tuple(times)
    assert p2 == tuple(tuple(p) for p in positions)
    assert y2 == (None if yaws is None else tuple(yaws))
    assert format_waypoints(t2, p2, y2) == text
    ref = MinimumSnap(t2, p2, y2)
    assert ref.sample(times[3]).position == pytest.approx(positions[3], abs=1e-9)


def test_parse_waypoints_separators():
    expected = ((0.0, 1.5, 3.0), ((0.0, 0.0, 1.0), (1.0, 0.0, 1.0), (1.0, 1.0, 2.0)), (0.0, 0.5, -1.0))
    for text in (
        "0 0 0 1 0; 1.5 1 0 1 0.5; 3 1 1 2 -1",
        "0 0 0 1 0\n1.5 1 0 1 0.5\n3 1 1 2 -1\n",
        "  0, 0, 0, 1, 0;\n 1.5,1,0,1,0.5 ;\r\n 3\t1 1 2 -1;  ",
        "0 0 0 1 0;; 1.5 1 0 1 5e-1;3e0 1 1 2 -1e0",
    ):
        assert parse_waypoints(text) == expected, text
    assert parse_waypoints("0 0 0 1; 2 0 0 2") == ((0.0, 2.0), ((0.0, 0.0, 1.0), (0.0, 0.0, 2.0)), None)


@pytest.mark.parametrize(
    "text, fragment",
    [
        ("0 0 0 1; 1 0 0", "row 2"),
        ("0 0 0 1; 1 0 0 1 0 7", "row 2"),
        ("0 0 0 1; 1 0 0 1 0.5", "row 2"),  # 4 then 5 columns
        ("0 0 0 1 0; 1 0 0 1; 2 0 0 1 0", "row 2"),
        ("0 0 0 1; 1 0 zero 1", "row 2"),
        ("0 0 0 1; 1 0 0 1; 2 nan 0 1", "row 3"),
        ("0 0 0 1; 1 0 0 inf", "row 2"),
        ("0 0 0 1; 2 0 0 1; 2 1 0 1", "row 3"),
        ("0 0 0 1; 2 0 0 1; 1 1 0 1", "row 3"),
        ("0 0 0 1", "at least 2"),
        ("", "at least 2"),
        (" ; \n ", "at least 2"),
    ],
)
def test_parse_waypoints_errors(text, fragment):
    with pytest.raises(ParameterError, match=fragment) as info:
        parse_waypoints(text)
    assert info.value.name == "waypoints"


def test_parse_waypoints_error_quotes_the_row():
    with pytest.raises(ParameterError, match=r"row 2 \('1 0 zero 1'\).*y = 'zero'"):
        parse_waypoints("0 0 0 1; 1 0 zero 1")
    with pytest.raises(ParameterError, match="must be a string"):
        parse_waypoints(None)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(REFERENCES))
def test_velocity_norm_max_is_exact(name):
    # sup |ṗ_d| (the speed the drag-compensated law's region must contain) against dense sampling.
    ref = REFERENCES[name]
    t0, t1 = ref.time_span()
    sampled = max(math.sqrt(sum(x * x for x in ref.sample(t).velocity)) for t in np.linspace(t0 - 1, t1 + 1, 20001))
    exact = ref.velocity_norm_max()
    assert sampled <= exact * (1 + 1e-12)
    assert exact == pytest.approx(sampled, rel=1e-6, abs=1e-12)


@pytest.mark.slow
def test_velocity_norm_max_of_many_segments():
    ref = _minsnap(17, 60, dt_low=0.3, dt_high=0.6)  # 1,000 samples a segment
    sampled = max(math.sqrt(sum(x * x for x in ref.sample(t).velocity))
                  for t in np.linspace(*ref.time_span(), 60001))
    exact = ref.velocity_norm_max()
    assert sampled <= exact * (1 + 1e-12)
    assert exact == pytest.approx(sampled, rel=1e-5)


def test_the_hermite_constants_are_the_exact_rationals_rounded():
    """M⁻¹ and G are rationals (G's denominators divide 198): exactly rounded, not a floating-point inverse."""
    from fractions import Fraction

    from fmu_controller.minimum_snap import _hermite_matrices

    minv, g = _hermite_matrices()
    assert minv[5, 0] == -126.0 and g[0, 0] == float(Fraction(1814400, 11))
    assert (g == g.T).all()
    for x in g.flat:
        assert abs(x * 198 - round(x * 198)) <= 1e-9 * max(1.0, abs(x * 198))


def test_minimum_snap_references_are_the_same_whatever_the_linear_algebra_kernel():
    """The set a floating-point inverse refused on one CPU kernel and accepted on another is accepted on all, and
    the samples agree to the solve's rounding (its small dense products still go through the kernel)."""
    import json
    import os
    import subprocess
    import sys

    waypoints = ("0.0 0.46925900735051884 -1.6598986791641692 2.2302467547295333;"
                 "0.001145408941836865 0.3520418115145145 2.3844889991463347 -2.5321911536475152;"
                 "0.0043677492031542215 -0.987030418401549 -1.7851316005561426 -1.063883730583002;"
                 "0.20846696317353966 -1.3852193943716486 -0.2410818685745856 -0.03449428745568543")
    code = ("import json, sys\nfrom fmu_controller.references import make_reference\n"
            "try:\n    r = make_reference('waypoints', waypoints=sys.argv[1])\n"
            "    print(json.dumps([list(r.sample(0.1 * k)[2]) for k in range(3)]))\n"
            "except Exception as e:\n    print(json.dumps(str(e)))\n")
    results = []
    for kernel in ("Haswell", "SandyBridge", "Prescott"):
        env = dict(os.environ, OPENBLAS_CORETYPE=kernel)
        run = subprocess.run([sys.executable, "-c", code, waypoints], capture_output=True, text=True, env=env,
                             timeout=120)
        assert run.returncode == 0, run.stderr
        results.append(json.loads(run.stdout))
    assert all(isinstance(r, list) for r in results), results  # built, not refused, on every kernel
    first = np.array(results[0])
    for other in results[1:]:
        np.testing.assert_allclose(np.array(other), first, rtol=1e-9, atol=1e-9 * np.abs(first).max())
