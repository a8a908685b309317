"""The controller with the adaptive thrust closed around a plant whose m and k_T differ from the
controller's, integrated by scipy at tight tolerance (the test's own reference integrator of paper
eqs. f1-f3, as in continuous_loop.py).

The estimate ϑ̂ is a state of the integration with ϑ̂̇ = Proj(-γ_ϑ a Φ), the continuous law. The
projection makes the vector field switch, so the integration is hybrid: free while ϑ̂ is inside
(or the rate points inwards), clamped at a bound while the rate points outwards; the switches are
located as events and the integration restarts there. With ``adaptive=False`` the controller flies
its nominal thrust m a / k_T and ϑ̂ stays at the nominal value.
"""

import numpy as np
from scipy.integrate import solve_ivp

from rigid_body import angular_acceleration, inertia_and_inverse, rotation_rate

FREE, LOWER, UPPER = 0, -1, 1


class AdaptiveTrajectory:
    def __init__(self, t, X, commands, theta, gain, kT_over_m, switches):
        self.t = t
        self.X = X
        self.position = X[:3]
        self.estimate = X[18]
        self.integral_W = X[19]
        self.commands = commands
        self.V = np.array([c.lyapunov for c in commands])
        self.W = np.array([c.lyapunov_decrease for c in commands])
        self.thrust = np.array([c.thrust for c in commands])
        self.ratio = np.array([c.thrust_ratio_estimate for c in commands])
        self.position_error = np.array([np.linalg.norm(c.position_error) for c in commands])
        self.theta = theta  # the plant's true m/k_T
        self.switches = switches  # (time, mode) where the projection switched
        # V_a = V + (k_T/m) ϑ̃²/(2 γ_ϑ) with the plant's true ϑ (inf when not adaptive: no such function)
        self.V_a = self.V + (kT_over_m * (theta - self.estimate) ** 2 / (2.0 * gain) if gain else np.inf)


def simulate(controller, reference, offset, R0, t_end, plant_mass, plant_k_T, adaptive=True, samples=2001,
             omega0=(0.0, 0.0, 0.0), rtol=1e-10, atol=1e-10, escape=None):
    """From p_d(0) + offset, at rest (relative to the reference), attitude R0, ϑ̂(0) = nominal m/k_T.

    With ``escape`` (m), the integration stops once the position error exceeds the initial one by
    that much (a vehicle drifting away; the trajectory then ends there and ``escaped`` is the time).
    """
    vehicle = controller.vehicle
    # the plant's inertia is the controller's: only m and k_T differ
    J, J_inv = inertia_and_inverse(vehicle.inertia)
    scale, gravity = plant_k_T / plant_mass, vehicle.gravity
    estimator = controller.new_estimator() if adaptive else None
    gain = estimator.gain if adaptive else 0.0
    lower = estimator.lower if adaptive else -np.inf
    upper = estimator.upper if adaptive else np.inf

    def compute(t, s):  # s: the state as a list of floats
        return controller.compute(tuple(s[:3]), tuple(s[3:6]), tuple(s[6:15]), tuple(s[15:18]), reference.sample(t),
                                  thrust_scale=s[18] if adaptive else None)

    def command(t, x):
        return compute(t, x.tolist())

    def rate(t, s):
        c = compute(t, s)
        return c, (-gain * c.a * c.phi if adaptive else 0.0)

    def rhs(t, x, mode):
        s = x.tolist()
        R, w = s[6:15], s[15:18]
        c, r = rate(t, s)
        a = scale * c.thrust
        return np.array(s[3:6] + [a * R[2], a * R[5], a * R[8] - gravity] + rotation_rate(R, w)
                        + angular_acceleration(J, J_inv, w, c.torque) + [0.0 if mode else r, c.lyapunov_decrease])

    limit = np.linalg.norm(offset) + (escape or 0.0)

    def escaped(t, x):
        return np.linalg.norm(x[:3] - reference.sample(t).position) - limit

    escaped.terminal = True
    escaped.direction = 1.0

    def events(mode):
        if not adaptive:
            return [escaped] if escape else None
        if mode == FREE:
            hit_upper = lambda t, x: x[18] - upper  # noqa: E731
            hit_lower = lambda t, x: x[18] - lower  # noqa: E731
            hit_upper.terminal = hit_lower.terminal = True
            hit_upper.direction, hit_lower.direction = 1.0, -1.0
            return [hit_upper, hit_lower]
        # clamped: leave when the rate turns inwards
        leave = lambda t, x: rate(t, x.tolist())[1]  # noqa: E731
        leave.terminal = True
        leave.direction = -1.0 if mode == UPPER else 1.0
        return [leave]

    start = reference.sample(0.0)
    x = np.concatenate([np.add(start.position, offset), start.velocity, np.asarray(R0).ravel(), omega0,
                        [controller.nominal_thrust_scale], [0.0]])
    t0, mode, pieces, switches, escaped_at = 0.0, FREE, [], [], None
    while True:
        sol = solve_ivp(lambda t, x, mode=mode: rhs(t, x, mode), (t0, t_end), x, method="DOP853", rtol=rtol,
                        atol=atol, dense_output=True, events=events(mode))
        assert sol.success, sol.message
        pieces.append((t0, sol.t[-1], sol.sol))
        if sol.status != 1:
            break
        if not adaptive:  # escaped
            t_end = escaped_at = sol.t[-1]
            break
        t0, x = sol.t[-1], sol.y[:, -1].copy()
        if mode == FREE:
            mode = UPPER if len(sol.t_events[0]) else LOWER
            x[18] = upper if mode == UPPER else lower
        else:
            mode = FREE
        switches.append((t0, mode))

    t = np.linspace(0.0, t_end, samples)
    X = np.empty((20, samples))
    for a, b, dense in pieces:
        k = (t >= a) & (t <= b)
        X[:, k] = dense(t[k])
    X[18] = np.clip(X[18], lower, upper)
    theta = plant_mass / plant_k_T
    run = AdaptiveTrajectory(t, X, [command(tk, X[:, k]) for k, tk in enumerate(t)], theta, gain, 1.0 / theta,
                             switches)
    run.escaped = escaped_at
    return run


def simulate_sampled(controller, reference, offset, R0, t_end, plant_mass, plant_k_T, step=0.001, substeps=4,
                     omega0=(0.0, 0.0, 0.0)):
    """The loop as the FMU runs it: at t_k = k h the command is computed from the state and ϑ̂(t_k),
    held over [t_k, t_k + h] (the plant integrated by RK4 with ``substeps`` steps), and ϑ̂ advanced
    once per step by ThrustEstimator.advance (exact integration of the held rate, then clipping).

    Returns (t, estimates, commands, states) at the sampling instants.
    """
    vehicle = controller.vehicle
    J, J_inv = inertia_and_inverse(vehicle.inertia)
    scale, gravity = plant_k_T / plant_mass, vehicle.gravity
    estimator = controller.new_estimator()
    start = reference.sample(0.0)
    x = np.concatenate([np.add(start.position, offset), start.velocity, np.asarray(R0).ravel(), omega0])

    def plant(x, thrust, torque):
        R, w = x[6:15], x[15:18]
        a = scale * thrust
        return x[3:6] + [a * R[2], a * R[5], a * R[8] - gravity] + rotation_rate(R, w) + angular_acceleration(
            J, J_inv, w, torque)

    def moved(x, k, h):
        return [xi + h * ki for xi, ki in zip(x, k)]

    steps = int(round(t_end / step))
    times, estimates, commands, states = [], [], [], []
    dt = step / substeps
    for k in range(steps + 1):
        t = k * step
        s = x.tolist()
        c = controller.compute(tuple(s[:3]), tuple(s[3:6]), tuple(s[6:15]), tuple(s[15:18]), reference.sample(t),
                               thrust_scale=estimator.estimate)
        times.append(t)
        estimates.append(estimator.estimate)
        commands.append(c)
        states.append(x.copy())
        if k == steps:
            break
        estimator.advance(step, c)
        for _ in range(substeps):
            k1 = plant(s, c.thrust, c.torque)
            k2 = plant(moved(s, k1, 0.5 * dt), c.thrust, c.torque)
            k3 = plant(moved(s, k2, 0.5 * dt), c.thrust, c.torque)
            k4 = plant(moved(s, k3, dt), c.thrust, c.torque)
            s = [xi + dt / 6.0 * (a + 2 * b + 2 * c3 + d) for xi, a, b, c3, d in zip(s, k1, k2, k3, k4)]
        x = np.array(s)
        # keep R a rotation (RK4 drifts off SO(3) slowly)
        u, _, vt = np.linalg.svd(x[6:15].reshape(3, 3))
        x[6:15] = (u @ vt).ravel()
    return np.array(times), np.array(estimates), commands, np.array(states)
