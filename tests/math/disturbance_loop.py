"""The controller with its disturbance estimator closed around a plant with a constant force, an isotropic
linear drag and (optionally) a mass the controller does not know, integrated by scipy at tight tolerance
(the test's own integrator of paper eqs. f1-f3, as in continuous_loop.py).

The estimator's states (velocity estimate, raw estimates, the filters' two lags, and ϑ̂) are states of
the integration, moved by DisturbanceEstimator.rates, the continuous law (ϑ̂ by the observer with the
force estimate, else by section 6's -γ_ϑ a Φ). Carried as extra states: ∫W, ∫Ψ·ε with ε = true v̇_Q - nominal v̇_Q (the acceleration
error of the estimates the command used), and ∫L|e|² (the observer's decrease). The projections are
not integrated as switches: a case chooses sets the estimates stay strictly inside, and the run
reports whether they did.
"""

import numpy as np
from scipy.integrate import solve_ivp

from rigid_body import angular_acceleration, inertia_and_inverse, rotation_rate

# state layout after the 18 rigid-body entries
VHAT, DRAW, DLAG, DFILT, CRAW, CLAG, CFILT, THETA, INT_W, INT_PSI, INT_OBS = (
    slice(18, 21), slice(21, 24), slice(24, 27), slice(27, 30), 30, 31, 32, 33, 34, 35, 36)
SIZE = 37


class DisturbanceTrajectory:
    def __init__(self, t, X, commands, estimator, observer_lyapunov):
        self.t, self.X, self.commands = t, X, commands
        self.V = np.array([c.lyapunov for c in commands])
        self.W = np.array([c.lyapunov_decrease for c in commands])
        self.thrust = np.array([c.thrust for c in commands])
        self.position_error = np.array([np.linalg.norm(c.position_error) for c in commands])
        self.force_raw, self.force_filtered = X[DRAW], X[DFILT]
        self.drag_raw, self.drag_filtered = X[CRAW], X[CFILT]
        self.force_lag, self.drag_lag = X[DLAG], X[CLAG]
        self.thrust_scale = X[THETA]
        self.integral_W, self.integral_psi, self.integral_observer = X[INT_W], X[INT_PSI], X[INT_OBS]
        self.V_o = observer_lyapunov
        self.certified = np.array([c.certified for c in commands])
        self.estimator = estimator


def _load(estimator, thrust, x):
    estimator.velocity_estimate = tuple(x[VHAT])
    estimator.force_raw, estimator.force_lag, estimator.force_filtered = (tuple(x[DRAW]), tuple(x[DLAG]),
                                                                          tuple(x[DFILT]))
    estimator.drag_raw, estimator.drag_lag, estimator.drag_filtered = x[CRAW], x[CLAG], x[CFILT]
    if thrust is not None:
        thrust.estimate = x[THETA]


def simulate(configured, offset, R0, t_end, force=(0.0, 0.0, 0.0), drag=0.0, mass_ratio=1.0, samples=1201,
             rtol=1e-10, atol=1e-10, omega0=(0.0, 0.0, 0.0)):
    """From p_d(0) + offset at rest (relative to the reference), attitude R0; estimates 0, v̂(0) = v_Q(0).

    The plant: m_t v̇_Q = k_T T n - m_t g e3 + force - drag v_Q with m_t = mass_ratio m.
    """
    controller, reference = configured.controller, configured.reference
    estimator, thrust = configured.disturbance_estimator, configured.estimator
    vehicle = controller.vehicle
    m, k_T, g = vehicle.mass, vehicle.k_T, vehicle.gravity
    m_t = mass_ratio * m
    J, J_inv = inertia_and_inverse(vehicle.inertia)
    F = np.asarray(force, dtype=float)
    F0, F1, F2 = (float(f) for f in force)
    drives_thrust = estimator.drives_thrust

    def compute(t, s):  # s: the state as a list of floats
        _load(estimator, thrust, s)
        return controller.compute(tuple(s[:3]), tuple(s[3:6]), tuple(s[6:15]), tuple(s[15:18]), reference.sample(t),
                                  s[THETA] if thrust is not None else None, estimator.sample(), psi=True)

    def command(t, x):
        return compute(t, x.tolist())

    def rhs(t, x):
        s = x.tolist()
        c = compute(t, s)
        R, w, vq = s[6:15], s[15:18], s[3:6]
        a = k_T * c.thrust / m_t
        acc = [a * R[2] + (F0 - drag * vq[0]) / m_t, a * R[5] + (F1 - drag * vq[1]) / m_t,
               a * R[8] - g + (F2 - drag * vq[2]) / m_t]
        # the acceleration the command believed: a n - g e3 + d̂_f/m - (δ + δ̂_f/m) v_Q
        sample = estimator.sample()
        f_hat = sample.force if sample.force is not None else (0.0, 0.0, 0.0)
        delta = controller.drag + sample.drag
        believed = [c.a * R[2 + 3 * i] - (g if i == 2 else 0.0) + f_hat[i] - delta * vq[i] for i in range(3)]
        error = [acc[i] - believed[i] for i in range(3)]
        rates = estimator.rates(c, tuple(vq), s[THETA] if drives_thrust else None)
        v_rate, d_rate, c_rate, d_lag_rate, d_filt_rate, c_lag_rate, c_filt_rate, theta_rate = rates
        if thrust is not None and not drives_thrust:  # section 6's law: ϑ̂' = -γ_ϑ a Φ (inside its interval)
            theta_rate = -thrust.gain * c.a * c.phi
        e = [vq[i] - s[VHAT][i] for i in range(3)]
        psi_error = c.psi[0] * error[0] + c.psi[1] * error[1] + c.psi[2] * error[2]
        return np.array(vq + acc + rotation_rate(R, w) + angular_acceleration(J, J_inv, w, c.torque) + list(v_rate)
                        + list(d_rate) + list(d_lag_rate) + list(d_filt_rate)
                        + [c_rate, c_lag_rate, c_filt_rate, theta_rate, c.lyapunov_decrease, psi_error,
                           estimator.observer_gain * (e[0] * e[0] + e[1] * e[1] + e[2] * e[2])])

    start = reference.sample(0.0)
    x0 = np.zeros(SIZE)
    x0[:3] = np.add(start.position, offset)
    x0[3:6] = start.velocity
    x0[6:15] = np.asarray(R0).ravel()
    x0[15:18] = omega0
    x0[VHAT] = start.velocity
    x0[THETA] = thrust.estimate if thrust is not None else 0.0
    sol = solve_ivp(rhs, (0.0, t_end), x0, method="DOP853", rtol=rtol, atol=atol, dense_output=True)
    assert sol.success, sol.message
    t = np.linspace(0.0, t_end, samples)
    X = sol.sol(t)
    commands = [command(tk, X[:, k]) for k, tk in enumerate(t)]

    # V_o = |e|²/2 + |d̃/m_t·m... |²: in acceleration units, D = d/m_t, c = Δ/m_t, ρ = k_T/m_t against the
    # estimates d̂/m, δ̂/m, 1/ϑ̂ with the weights of the gains γ_d/m, γ_δ/m, γ_ρ.
    e = X[3:6] - X[VHAT]
    V_o = 0.5 * np.sum(e * e, axis=0)
    if estimator.estimates_force:
        D_err = F[:, None] / m_t - X[DRAW] / m
        V_o += 0.5 * np.sum(D_err * D_err, axis=0) / (estimator.force_gain / m)
    if estimator.estimates_drag:
        c_err = drag / m_t - X[CRAW] / m
        V_o += 0.5 * c_err * c_err / (estimator.drag_gain / m)
    if drives_thrust:
        r_err = k_T / m_t - 1.0 / X[THETA]
        V_o += 0.5 * r_err * r_err / estimator.thrust_gain
    return DisturbanceTrajectory(t, X, commands, estimator, V_o)
