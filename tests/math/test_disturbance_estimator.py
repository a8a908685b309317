"""The disturbance observer and the estimates' filters (docs/controller.md, section 9), and the configuration
that builds them: filters against their exact solution, the convex-combination property in continuous and
discrete time, the sampled observer's exact error decay, the observer's Lyapunov function, the command's
observer inputs against the plant they model, Ψ through the quadrotor-level command, the sets and the thrust
bound, the parameter checks, and the estimator's state."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from continuous_loop import INERTIA, rotation_x, rotation_z, skew
from fmu_controller.configuration import configure
from fmu_controller.disturbance import DisturbanceEstimator
from fmu_controller.errors import InfeasibleReferenceError, ParameterError
from fmu_controller.feasibility import check_feasibility
from fmu_controller.quadrotor import ControllerGains, QuadrotorController, VehicleParameters
from fmu_controller.references import make_reference
from quadfmu.system.vehicles import fmu_parameters, load_vehicle

G = 9.81
EPS = np.finfo(float).eps


class Command:
    """What the estimator reads from a command."""

    def __init__(self, acceleration, jerk=(0.0, 0.0, 0.0), thrust=0.0, direction=(0.0, 0.0, 1.0)):
        self.observer_acceleration = tuple(acceleration)
        self.observer_jerk = tuple(jerk)
        self.thrust = thrust
        self.thrust_direction = tuple(direction)


def estimator(force=(4.0, 2.5), drag=(4.0, 0.5), mass=1.3, L=4.0, k=3.0, thrust=None):
    return DisturbanceEstimator(mass, L, k, force, drag, thrust)


def random_in_ball(rng, radius):
    x = rng.normal(size=3)
    return tuple(x / np.linalg.norm(x) * radius * rng.uniform(0, 1) ** (1 / 3))


# ------------------------------------------------------------------------------------------ the filters

def test_the_filter_step_is_the_exact_solution_with_the_estimate_held():
    """z' = k (x - z), x_f' = k (z - x_f) with x held over h: the step against the matrix exponential."""
    rng = np.random.default_rng(1)
    for _ in range(200):
        est = estimator(k=rng.uniform(0.5, 20.0))
        k = est.filter_bandwidth
        x, z, f = (random_in_ball(rng, est.force_max) for _ in range(3))
        c_raw, c_lag, c_filt = rng.uniform(0, est.drag_max, size=3)
        est.force_raw, est.force_lag, est.force_filtered = x, z, f
        est.drag_raw, est.drag_lag, est.drag_filtered = c_raw, c_lag, c_filt
        est.velocity_estimate = (0.0, 0.0, 0.0)
        h = rng.choice([1e-3, 0.01, 0.3, 2.0])
        est.advance(h, Command((0.0, 0.0, 0.0)), (0.0, 0.0, 0.0))  # zero observer error: the raw estimates stay
        M = expm(np.array([[-k, 0.0, k], [k, -k, 0.0], [0.0, 0.0, 0.0]]) * h)  # (z, x_f, x)
        for j in range(3):
            exact = M @ np.array([z[j], f[j], x[j]])
            assert est.force_lag[j] == pytest.approx(exact[0], abs=1e-12)
            assert est.force_filtered[j] == pytest.approx(exact[1], abs=1e-12)
        exact = M @ np.array([c_lag, c_filt, c_raw])
        assert (est.drag_lag, est.drag_filtered) == pytest.approx(tuple(exact[:2]), abs=1e-12)
        assert est.force_raw == x and est.drag_raw == c_raw


def test_the_sample_derivatives_are_the_filters_rates():
    """d/dt (x_f/m) = k (z - x_f)/m and d²/dt² (x_f/m) = k² (x - 2 z + x_f)/m: from rates()."""
    rng = np.random.default_rng(2)
    est = estimator()
    for _ in range(50):
        est.force_raw, est.force_lag, est.force_filtered = (random_in_ball(rng, est.force_max) for _ in range(3))
        est.drag_raw, est.drag_lag, est.drag_filtered = rng.uniform(0, est.drag_max, size=3)
        est.velocity_estimate = (0.1, 0.2, 0.3)
        s = est.sample()
        rates = est.rates(Command((0.0, 0.0, 0.0)), (0.1, 0.2, 0.3))  # e = 0: the raw estimates at rest
        _, d_raw, c_raw, d_lag, d_filt, c_lag, c_filt, _ = rates
        assert d_raw == (0.0, 0.0, 0.0) and c_raw == 0.0
        m, k = est.mass, est.filter_bandwidth
        assert np.allclose(s.force_rate, np.array(d_filt) / m, rtol=1e-14, atol=1e-15)
        assert np.allclose(s.force_acceleration, k * (np.array(d_lag) - np.array(d_filt)) / m, rtol=1e-13, atol=1e-14)
        assert s.drag_rate == pytest.approx(c_filt / m, rel=1e-14, abs=1e-15)
        assert s.drag_acceleration == pytest.approx(k * (c_lag - c_filt) / m, rel=1e-13, abs=1e-14)
        assert s.force_estimate == est.force_filtered and s.drag_estimate == est.drag_filtered
        assert np.allclose(s.force, np.array(est.force_filtered) / m) and s.drag == est.drag_filtered / m


def test_the_discrete_filter_weights_are_a_convex_combination_for_every_step():
    """x_f ← e^{-kh} x_f + kh e^{-kh} z + (1 - (1 + kh) e^{-kh}) x: weights ≥ 0 (e^{kh} ≥ 1 + kh), sum 1;
    the last one is the critically damped step response, monotone from 0 to 1."""
    kh = np.concatenate([np.geomspace(1e-9, 1e3, 2000), [0.0]])
    lag = np.exp(-kh)
    ramp = kh * lag
    rest = 1.0 - lag - ramp
    assert np.all(rest >= -EPS) and np.all(ramp >= 0) and np.all(lag >= 0)
    assert np.all(np.diff(np.sort(rest)) >= 0)
    assert np.allclose(lag + ramp + rest, 1.0, atol=EPS)


def test_the_filtered_estimates_stay_in_the_sets_in_discrete_and_continuous_time():
    """Any raw sequence in the ball (interval), any steps: both lags stay in it; and the continuous filter
    driven by a raw estimate that runs along the ball's surface never leaves the ball."""
    rng = np.random.default_rng(3)
    est = estimator(k=7.0)
    worst = 0.0
    for _ in range(10):
        est.reset()
        est.velocity_estimate = (0.0, 0.0, 0.0)
        for _ in range(200):
            # inside, or on the sphere (where a filter that overshot would leave the ball)
            est.force_raw = random_in_ball(rng, est.force_max) if rng.uniform() < 0.5 else tuple(
                rng.choice([-1.0, 1.0], size=3) * est.force_max / math.sqrt(3))
            est.drag_raw = rng.choice([0.0, est.drag_max, rng.uniform(0, est.drag_max)])
            est.advance(rng.choice([1e-3, 0.05, 0.5, 3.0]), Command((0, 0, 0)), (0.0, 0.0, 0.0))
            for x in (est.force_lag, est.force_filtered):
                assert math.isfinite(sum(x))
                worst = max(worst, np.linalg.norm(x) / est.force_max)
            assert 0.0 <= est.drag_lag <= est.drag_max and 0.0 <= est.drag_filtered <= est.drag_max
    assert worst <= 1.0
    # continuous: x(t) on the sphere, turning; z and x_f from x(0) at rest
    k, radius = 3.0, 2.0

    def rhs(t, y):
        x = radius * np.array([math.cos(2 * t), math.sin(2 * t) * math.cos(t), math.sin(2 * t) * math.sin(t)])
        return np.concatenate([k * (x - y[:3]), k * (y[:3] - y[3:])])

    y0 = np.array([radius, 0, 0, radius, 0, 0], dtype=float)
    sol = solve_ivp(rhs, (0, 8), y0, rtol=1e-10, atol=1e-12, dense_output=True)
    Y = sol.sol(np.linspace(0, 8, 2001))
    assert np.max(np.linalg.norm(Y[:3], axis=0)) <= radius * (1 + 1e-9)
    assert np.max(np.linalg.norm(Y[3:], axis=0)) <= radius * (1 + 1e-9)


# ------------------------------------------------------------------------------------------ the observer

def test_the_sampled_observer_error_decays_exactly_when_the_model_is_right():
    """If the measured velocity moves as the model predicts over the step (v_Q + h A + h²/2 Ȧ) and the raw
    estimates are the truth, e ← e^{-Lh} e and the estimates move by their gains times e (1 - e^{-Lh})/L."""
    rng = np.random.default_rng(4)
    for _ in range(100):
        est = estimator(L=rng.uniform(0.5, 10.0))
        est.force_raw = random_in_ball(rng, 0.5 * est.force_max)
        est.drag_raw = rng.uniform(0.1, 0.4)
        vq = rng.normal(size=3)
        e = rng.normal(size=3) * 0.1
        est.velocity_estimate = tuple(vq - e)
        A, Ad = rng.normal(size=3), rng.normal(size=3)
        h = rng.choice([1e-3, 0.01, 0.1])
        d0, c0 = np.array(est.force_raw), est.drag_raw
        est.advance(h, Command(A, Ad), tuple(vq))
        vq_next = vq + h * A + 0.5 * h * h * Ad
        L = est.observer_gain
        assert np.allclose(vq_next - np.array(est.velocity_estimate), math.exp(-L * h) * e, rtol=1e-9, atol=1e-13)
        integral = (1.0 - math.exp(-L * h)) / L
        assert np.allclose(np.array(est.force_raw), d0 + est.force_gain * integral * e, rtol=1e-12, atol=1e-14)
        assert est.drag_raw == pytest.approx(c0 - est.drag_gain * integral * float(vq @ e), rel=1e-12, abs=1e-14)


def test_the_discrete_projections_never_move_an_estimate_away_from_a_truth_in_the_set():
    rng = np.random.default_rng(5)
    est = estimator()
    for _ in range(2000):
        x = tuple(rng.normal(size=3) * rng.choice([0.5, 3.0, 30.0]))
        truth = np.array(random_in_ball(rng, est.force_max))
        assert np.linalg.norm(np.array(est._in_ball(x)) - truth) <= np.linalg.norm(np.array(x) - truth) + 1e-12
        assert np.linalg.norm(est._in_ball(x)) <= est.force_max * (1 + 1e-15)
        y, c = rng.normal() * 2.0, rng.uniform(0, est.drag_max)
        assert abs(est._in_interval(y) - c) <= abs(y - c)


@pytest.mark.slow
def test_the_observer_lyapunov_function_along_a_plant_it_models():
    """ė = (D - D̂) - (c - ĉ) v_Q - L e (+ (ρ - ρ̂) T n with the thrust scale): V_o = |e|²/2 + |D̃|²/(2 γ_D)
    + c̃²/(2 γ_c) + ρ̃²/(2 γ_ρ) has V_o' = -L|e|² (no projection active), and on a circle (v_Q turning,
    n tilting) every estimate converges to the truth; with the thrust scale more slowly (τ ≈ 27 s here): the
    tilt of 11 degrees is all that tells a thrust-scale error from a vertical force."""
    m, L = 1.3, 4.0
    for with_thrust in (False, True):
        est = estimator(force=(m * 4.0, 10.0), drag=(m * 4.0, 2.0), mass=m, L=L,
                        thrust=(0.3, 0.5, 2.0) if with_thrust else None)
        D, c, rho = np.array([0.6, -0.4, 0.3]), 0.25, 1.0 / 1.1

        D0, D1, D2 = D.tolist()

        def plant(t):  # v_Q on a tilted circle, T and n of a vehicle that flies it (floats: a few µs a call)
            w = 1.3
            vq = (-math.sin(w * t) * 1.5, math.cos(w * t) * 1.5, 0.3 * math.sin(0.7 * t) * 1.5)
            acc = (-math.cos(w * t) * w * 1.5, -math.sin(w * t) * w * 1.5, 0.3 * 0.7 * math.cos(0.7 * t) * 1.5)
            thrust_vector = (acc[0] - D0 + c * vq[0], acc[1] - D1 + c * vq[1], acc[2] + G - D2 + c * vq[2])  # ρ T n
            size = math.sqrt(sum(x * x for x in thrust_vector))
            return vq, acc, size / rho, tuple(x / size for x in thrust_vector)

        def rhs(t, y):
            vq, acc, T, n = plant(t)
            s = y.tolist()
            est.velocity_estimate, est.force_raw, est.drag_raw = tuple(s[:3]), tuple(s[3:6]), s[6]
            rho_hat = 1.0 / s[7] if with_thrust else rho
            f, d = est.force_raw, est.drag_raw
            model = tuple(rho_hat * T * n[i] - (G if i == 2 else 0.0) + (f[i] - d * vq[i]) / m for i in range(3))
            rates = est.rates(Command(model, thrust=T, direction=n), vq, s[7] if with_thrust else None)
            e = [vq[i] - s[i] for i in range(3)]
            return np.array([*rates[0], *rates[1], rates[2], rates[7], L * (e[0] * e[0] + e[1] * e[1] + e[2] * e[2])])

        # δ̂ starts inside (at 0 the projection would hold it while the rate points outwards)
        y0 = np.concatenate([np.add(plant(0.0)[0], [0.03, -0.02, 0.01]), [0, 0, 0], [0.5 * m], [1.0], [0.0]])
        t_end = 250.0 if with_thrust else 60.0
        times = np.linspace(0, t_end, 3001)
        sol = solve_ivp(rhs, (0, t_end), y0, method="DOP853", rtol=1e-11, atol=1e-12, dense_output=True)
        Y = sol.sol(times)
        vq = np.array([plant(t)[0] for t in times]).T
        e = vq - Y[:3]
        D_err, c_err = D[:, None] - Y[3:6] / m, c - Y[6] / m
        V_o = 0.5 * np.sum(e * e, axis=0) + 0.5 * np.sum(D_err ** 2, axis=0) / 4.0 + 0.5 * c_err ** 2 / 4.0
        if with_thrust:
            V_o += 0.5 * (rho - 1.0 / Y[7]) ** 2 / est.thrust_gain
        assert np.max(np.abs(V_o - V_o[0] + Y[8])) < 1e-8 * V_o[0]
        assert np.all(np.diff(V_o) <= 1e-10 * V_o[0])
        assert np.linalg.norm(D_err[:, -1]) < 1e-4 and abs(c_err[-1]) < 1e-4
        if with_thrust:
            assert abs(1.0 / Y[7, -1] - rho) < 1e-4


# ------------------------------------------------------------------------------------------ the command

VEHICLE = VehicleParameters(mass=1.3, inertia=INERTIA, k_T=0.9, gravity=G)
ESTIMATES = dict(adaptive_force=True, adaptive_drag=True, force_estimate_max=2.0, drag_estimate_max=0.6)


def random_estimator_state(rng, est):
    est.force_raw, est.force_lag, est.force_filtered = (random_in_ball(rng, est.force_max) for _ in range(3))
    est.drag_raw, est.drag_lag, est.drag_filtered = (rng.uniform(0, est.drag_max) for _ in range(3))
    est.velocity_estimate = tuple(rng.normal(size=3))


def command_cases(seed, count=30):
    rng = np.random.default_rng(seed)
    reference = make_reference("figure8", center=(0, 0, 1), size=1.0, period=9.0)
    for option in (1, 2):
        for saturation in ("sqrt", "tanh"):
            for adaptive in (False, True):
                for known in ((0.0, 0.0, 0.0), (0.1, 0.1, 0.25)):
                    if adaptive and known[0]:
                        continue  # refused: the known drag needs the mass the adaptation does not know
                    gains = ControllerGains(double_integrator=option, saturation=saturation, adaptive_thrust=adaptive,
                                            thrust_ratio_max=2.0, **ESTIMATES)
                    vehicle = VehicleParameters(1.3, INERTIA, k_T=0.9, gravity=G, drag=known)
                    controller = QuadrotorController(vehicle, gains)
                    est = controller.new_disturbance_estimator()
                    for _ in range(count):
                        random_estimator_state(rng, est)
                        R = rotation_z(rng.uniform(-3, 3)) @ rotation_x(rng.uniform(0, 1.5))
                        pos, vel, w = rng.normal(size=3) * 2, rng.normal(size=3), rng.normal(size=3)
                        scale = rng.uniform(0.7, 1.8) * 1.3 / 0.9 if adaptive else None
                        yield (controller, est, pos, vel, R, w, reference.sample(rng.uniform(0, 9)), scale)


def test_psi_of_the_command_is_the_gradient_of_V_in_the_measured_velocity():
    """Ψ = ∂V/∂v_Q with position, R, ω, the reference and the estimator's state held, both options and
    saturations, with and without the adaptive thrust and a known drag."""
    checked = 0
    for controller, est, pos, vel, R, w, ref, scale in command_cases(6, 12):
        sample = est.sample()
        c = controller.compute(pos, vel, tuple(R.ravel()), tuple(w), ref, scale, sample, psi=True)
        if c.attitude_error > 1.95:
            continue
        for j in range(3):
            def V(h):
                shifted = vel.copy()
                shifted[j] += h
                return controller.compute(pos, shifted, tuple(R.ravel()), tuple(w), ref, scale, sample).lyapunov

            h = 1e-4
            values = [V(k * h) for k in (-2, -1, 1, 2)]
            fd = (values[0] - 8 * values[1] + 8 * values[2] - values[3]) / (12 * h)
            assert abs(c.psi[j] - fd) <= 1e-7 * (1 + abs(fd)) + 10 * EPS * max(map(abs, values)) / h
        if scale is not None:
            assert c.phi == pytest.approx(np.dot(c.psi, R[:, 2]), rel=1e-12, abs=1e-12)
        checked += 1
    assert checked > 130


def test_the_observer_inputs_are_the_plant_the_model_describes():
    """A = the model plant's v̇_Q at the command's thrust with the raw estimates as its disturbance, and
    Ȧ = the rate of that with the thrust and the raw estimates held, along the model (ṅ = ω3 × n, v̇_Q = A)."""
    for controller, est, pos, vel, R, w, ref, scale in command_cases(7, 6):
        c = controller.compute(pos, vel, tuple(R.ravel()), tuple(w), ref, scale, est.sample())
        m, k_T, g = controller.vehicle.mass, controller.vehicle.k_T, controller.vehicle.gravity
        d1, _, d3 = controller.vehicle.drag
        rho = 1.0 / scale if scale is not None else k_T / m  # the believed k_T/m

        def model(R_, vq):
            n = R_[:, 2]
            drag = R_ @ np.diag([d1, d1, d3]) @ R_.T @ vq / m
            return (rho * c.thrust * n - np.array([0, 0, g]) - drag
                    + (np.array(est.force_raw) - est.drag_raw * vq) / m)

        A = model(R, vel)
        assert np.allclose(c.observer_acceleration, A, rtol=1e-12, atol=1e-12)
        h = 1e-5
        Rw = lambda s: R @ expm(skew(w) * s)  # noqa: E731 - the body rotating at ω
        fd = (model(Rw(h), vel + h * A) - model(Rw(-h), vel - h * A)) / (2 * h)
        assert np.allclose(c.observer_jerk, fd, rtol=1e-6, atol=1e-7 * (1 + np.abs(fd).max()))
        assert np.allclose(c.thrust_direction, R[:, 2] / np.linalg.norm(R[:, 2]))


def test_without_a_disturbance_sample_the_command_is_the_law_without_estimates():
    """An estimator configured but not passed (quadfmu check's torque along the reference): today's law."""
    on = QuadrotorController(VEHICLE, ControllerGains(**ESTIMATES))
    off = QuadrotorController(VEHICLE, ControllerGains())
    rng = np.random.default_rng(8)
    ref = make_reference("circle", center=(0, 0, 1), size=1.0, period=5.0)
    for _ in range(20):
        R = rotation_z(rng.uniform(-3, 3)) @ rotation_x(rng.uniform(0, 1.5))
        args = (tuple(rng.normal(size=3)), tuple(rng.normal(size=3)), tuple(R.ravel()), tuple(rng.normal(size=3)),
                ref.sample(rng.uniform(0, 5)))
        assert on.compute(*args) == off.compute(*args)


def test_zero_estimates_are_the_law_without_them():
    """Fresh estimates (all 0): the same thrust, torque, V and W as the law without estimation."""
    rng = np.random.default_rng(9)
    ref = make_reference("figure8", center=(0, 0, 1), size=1.0, period=9.0)
    for option in (1, 2):
        off = QuadrotorController(VEHICLE, ControllerGains(double_integrator=option))
        on = QuadrotorController(VEHICLE, ControllerGains(double_integrator=option, **ESTIMATES))
        sample = on.new_disturbance_estimator().sample()
        for _ in range(30):
            R = rotation_z(rng.uniform(-3, 3)) @ rotation_x(rng.uniform(0, 1.5))
            args = (tuple(rng.normal(size=3)), tuple(rng.normal(size=3) * 2), tuple(R.ravel()),
                    tuple(rng.normal(size=3)), ref.sample(rng.uniform(0, 9)))
            a, b = off.compute(*args), on.compute(*args, disturbance=sample)
            for x, y in zip(a[:12], b[:12]):
                assert np.allclose(x, y, rtol=1e-12, atol=1e-12)


# ------------------------------------------------------------------------------------------ sets and bounds

def flat(vehicle="quadrotor_1kg", **changes):
    return fmu_parameters(load_vehicle(vehicle), "controller") | changes


@pytest.mark.parametrize("option", [1, 2])
@pytest.mark.parametrize("kind", ["hover", "circle", "figure8"])
def test_feasibility_and_the_thrust_bound_over_the_estimates_sets(option, kind):
    """The formulas of section 9, and at random states in the region with estimates anywhere in their sets
    (the boundary included) T* never vanishes and |T| never exceeds the bound."""
    parameters = flat(double_integrator=option, trajectory=kind, trajectory_period=1 / 0.3 if kind == "circle" else 10.0,
                      adaptive_force=True, adaptive_drag=True, force_estimate_max=0.6, drag_estimate_max=0.3)
    config = configure(parameters.__getitem__)
    controller, region = config.controller, config.drag_region
    m, k_T = parameters["mass"], parameters["k_T"]
    nominal = check_feasibility(controller.u_norm_bound, config.reference, G, m, k_T)
    lo, hi, u = nominal.min_gravity_norm, nominal.max_gravity_norm, controller.u_norm_bound
    F, D = 0.6 / m, 0.3 / m
    assert region.feasibility_speed == pytest.approx((lo - F - u) / D)
    assert region.thrust_speed == pytest.approx((parameters["thrust_limit"] * k_T / m - hi - F - u) / D)
    assert config.thrust_bound == pytest.approx(m * (hi + F + u + D * region.speed_limit) / k_T)
    assert config.thrust_bound <= parameters["thrust_limit"] * (1 + 1e-12)
    est = config.disturbance_estimator
    rng = np.random.default_rng(10)
    for _ in range(300):
        random_estimator_state(rng, est)
        if rng.uniform() < 0.3:  # on the boundary
            f = np.array(est.force_filtered)
            est.force_filtered = tuple(f / np.linalg.norm(f) * est.force_max)
            est.drag_filtered = est.drag_max
        R = rotation_z(rng.uniform(-3, 3)) @ rotation_x(rng.uniform(-3, 3))
        direction = rng.normal(size=3)
        velocity = direction / np.linalg.norm(direction) * region.speed_limit * rng.uniform(0, 1)
        c = controller.compute(tuple(rng.normal(size=3) * 20), tuple(velocity), tuple(R.ravel()),
                               tuple(rng.normal(size=3)), config.reference.sample(rng.uniform(0, 20)), None, est.sample())
        assert c.certified
        assert abs(c.thrust) <= config.thrust_bound * (1 + 1e-12)


def test_the_force_estimate_takes_its_share_of_the_feasibility_margin():
    # Option 2 on hover: inf|g e3 + p̈_d| - sup|u| = 9.81 - 6.928 = 2.88 m/s²: force_estimate_max 2.8 N on 1 kg goes,
    # 2.9 N does not (named, with the numbers).
    configure(flat(adaptive_force=True, force_estimate_max=2.8, trajectory="hover").__getitem__)
    with pytest.raises(InfeasibleReferenceError, match=r"inf\|g e3 \+ p̈_d\| - force_estimate_max/m = 9.81 - 2.9 = "
                                                       r"6.91 m/s²") as error:
        configure(flat(adaptive_force=True, force_estimate_max=2.9, trajectory="hover").__getitem__)
    assert error.value.name == "force_estimate_max"
    # with the thrust limit: the adaptive thrust multiplies the whole bound
    with pytest.raises(InfeasibleReferenceError, match="thrust_ratio_max = 1.15"):
        configure(flat("crazyflie", double_integrator=1, adaptive_force=True, force_estimate_max=0.0398,
                       adaptive_thrust=True).__getitem__)


def test_a_drag_estimate_too_large_for_the_reference_speed_is_refused():
    with pytest.raises(InfeasibleReferenceError, match=r"sup\|ṗ_d\| = 1.88496 m/s is not below") as error:
        configure(flat(adaptive_drag=True, drag_estimate_max=2.0, trajectory="circle",
                       trajectory_period=1 / 0.3).__getitem__)
    assert error.value.name == "drag_estimate_max"


@pytest.mark.parametrize("changes, match", [
    (dict(adaptive_force="yes"), "adaptive_force = 'yes' must be a Boolean"),
    (dict(adaptive_drag=2), "adaptive_drag = 2 must be a Boolean"),
    (dict(adaptive_force=True, force_adaptation_gain=0.0), "force_adaptation_gain = 0.0 must be positive"),
    (dict(adaptive_force=True, force_estimate_max=-1.0), "force_estimate_max = -1.0 must be positive"),
    (dict(adaptive_force=True, force_estimate_max=math.inf), "force_estimate_max = inf must be finite"),
    (dict(adaptive_drag=True, drag_adaptation_gain=math.nan), "drag_adaptation_gain = nan must be finite"),
    (dict(adaptive_drag=True, drag_estimate_max=0.0), "drag_estimate_max = 0.0 must be positive"),
    (dict(adaptive_drag=True, drag_estimate_max=2e6), r"drag_estimate_max = 2000000.0 N s/m must not exceed 1e\+06"),
    (dict(adaptive_drag=True, disturbance_observer_gain=-4.0), "disturbance_observer_gain = -4.0 must be positive"),
    (dict(adaptive_force=True, disturbance_filter_bandwidth=0.0), "disturbance_filter_bandwidth = 0.0 must be positive"),
])
def test_estimation_parameters_are_checked_and_named(changes, match):
    with pytest.raises(ParameterError, match=match) as error:
        configure(flat(**changes).__getitem__)
    name = next(k for k in changes if k not in ("adaptive_force", "adaptive_drag") or len(changes) == 1)
    assert error.value.name == name
    # each is checked only when its estimate is on
    off = flat(**changes) | {"adaptive_force": False, "adaptive_drag": False}
    if not any(isinstance(changes.get(k), (str, int)) and not isinstance(changes.get(k), bool)
               for k in ("adaptive_force", "adaptive_drag")):
        assert configure(off.__getitem__).disturbance_estimator is None


def test_the_vehicle_files_derive_the_estimation_defaults():
    for vehicle in ("quadrotor_1kg", "crazyflie"):
        data = load_vehicle(vehicle)
        m, g, c = data["vehicle"]["mass"], data["vehicle"]["gravity"], data["controller"]
        L = c["disturbance_observer_gain"]
        assert c["force_adaptation_gain"] == pytest.approx(m * (L / 2) ** 2)
        assert c["drag_adaptation_gain"] == pytest.approx(m * (L / 2) ** 2)
        assert c["force_estimate_max"] == pytest.approx(0.1 * m * g)
        assert c["drag_estimate_max"] == pytest.approx(0.25 * m)
        assert c["adaptive_drag"] is True and c["adaptive_force"] is False  # the defaults (section 9)


# ------------------------------------------------------------------------------------------ the state

def test_the_state_round_trips_and_values_outside_the_sets_are_refused():
    rng = np.random.default_rng(11)
    est = estimator()
    random_estimator_state(rng, est)
    saved = est.state()
    other = estimator()
    other.restore(saved)
    assert other.state() == saved
    fresh = estimator()
    assert fresh.state() == (None, (0.0,) * 3, (0.0,) * 3, (0.0,) * 3, 0.0, 0.0, 0.0)
    bad = list(saved)
    bad[3] = (3.0, 0.0, 0.0)
    with pytest.raises(ParameterError, match="filtered force estimate = .* above force_estimate_max = 2.5") as error:
        other.restore(tuple(bad))
    assert error.value.name == "filtered force estimate"
    bad = list(saved)
    bad[5] = -0.1
    with pytest.raises(ParameterError, match=r"drag filter = -0.1 N s/m is outside \[0, 0.5\]"):
        other.restore(tuple(bad))
    bad = list(saved)
    bad[0] = (0.0, math.nan, 0.0)
    with pytest.raises(ParameterError, match=r"velocity estimate\[2\] = nan must be finite"):
        other.restore(tuple(bad))
    with pytest.raises(ParameterError, match="is not seven entries"):
        other.restore(saved[:6])
    assert other.state() == saved  # a refused restore changes nothing
    # a configuration without the drag estimate holds it at 0: a state with one is refused
    force_only = DisturbanceEstimator(1.3, 4.0, 3.0, (4.0, 2.5), None)
    with pytest.raises(ParameterError, match="drag estimate"):
        force_only.restore(saved)
