"""The controller closed around the rigid-body equations, integrated by scipy at tight tolerance.

This is the test's own reference integrator of paper eqs. f1-f3 (independent
of ``fmu_plant``): the controller is evaluated continuously, not sampled, so
the Lyapunov identity dV/dt = -W must hold to integration accuracy.
``drag`` adds the plant's linear drag force -R diag(drag) Rᵀ v to the equations.
"""

import math

import numpy as np
from scipy.integrate import solve_ivp

from fmu_controller.quadrotor import QuadrotorController
from rigid_body import angular_acceleration, inertia_and_inverse, rotation_rate

# A ~1 kg quadrotor with small products of inertia, so that the full J is exercised.
INERTIA = ((0.0082, 0.0001, -0.0002), (0.0001, 0.0084, 0.0003), (-0.0002, 0.0003, 0.0145))


def rotation_x(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rotation_z(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def skew(w):
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


class Trajectory:
    def __init__(self, t, X, commands):
        self.t = t
        self.X = X
        self.position = X[:3]
        self.rotation = X[6:15]
        self.integral_W = X[18]
        self.commands = commands
        self.V = np.array([c.lyapunov for c in commands])
        self.W = np.array([c.lyapunov_decrease for c in commands])
        self.thrust = np.array([c.thrust for c in commands])
        self.position_error = np.array([np.linalg.norm(c.position_error) for c in commands])
        self.yaw_error = np.array([c.yaw_error for c in commands])


def simulate(controller: QuadrotorController, reference, offset, R0, t_end, samples=2001, omega0=(0.0, 0.0, 0.0),
             drag=None):
    """Integrate from p_d(0) + offset, at rest, attitude R0; ∫W carried as an extra state.

    ``drag``: body-frame linear drag coefficients of the plant (N s/m), None for none.
    """
    vehicle = controller.vehicle
    D = None if drag is None else [d / vehicle.mass for d in drag]
    J, J_inv = inertia_and_inverse(vehicle.inertia)
    scale = vehicle.k_T / vehicle.mass
    gravity = vehicle.gravity

    def compute(t, s):  # s: the state as a list of floats
        return controller.compute(tuple(s[:3]), tuple(s[3:6]), tuple(s[6:15]), tuple(s[15:18]), reference.sample(t))

    def command(t, x):
        return compute(t, x.tolist())

    def rhs(t, x):
        s = x.tolist()
        R, w = s[6:15], s[15:18]
        c = compute(t, s)
        a = scale * c.thrust
        acc = [a * R[2], a * R[5], a * R[8] - gravity]
        if D is not None:  # - R diag(drag) Rᵀ v / m
            v0, v1, v2 = s[3:6]
            body = [D[j] * (R[j] * v0 + R[3 + j] * v1 + R[6 + j] * v2) for j in range(3)]
            acc = [acc[i] - (R[3 * i] * body[0] + R[3 * i + 1] * body[1] + R[3 * i + 2] * body[2]) for i in range(3)]
        return np.array(s[3:6] + acc + rotation_rate(R, w) + angular_acceleration(J, J_inv, w, c.torque)
                        + [c.lyapunov_decrease])

    start = reference.sample(0.0)
    x0 = np.concatenate([np.add(start.position, offset), start.velocity, np.asarray(R0).ravel(), omega0, [0.0]])
    sol = solve_ivp(rhs, (0.0, t_end), x0, method="DOP853", rtol=1e-10, atol=1e-10, dense_output=True)
    assert sol.success, sol.message
    t = np.linspace(0.0, t_end, samples)
    X = sol.sol(t)
    return Trajectory(t, X, [command(tk, X[:, k]) for k, tk in enumerate(t)])
