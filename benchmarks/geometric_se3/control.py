"""The geometric tracking controller on SE(3) of Lee, Leok and McClamroch (2010), z up.

T. Lee, M. Leok and N. H. McClamroch, "Geometric tracking control of a
quadrotor UAV on SE(3)", IEEE CDC 2010, section IV (position tracking). The
paper's world frame has e3 pointing down; here e3 points up, so the desired
force is

    A = -k_x e_x - k_v e_v + m g e3 + m ẍ_d,    f = A · R e3,    b3c = A/|A|

with b2c = b3c × b1d / |b3c × b1d|, R_c = [b2c × b3c, b2c, b3c] and

    M = -k_R e_R - k_Ω e_Ω + Ω × JΩ - J (Ω̂ Rᵀ R_c Ω_c - Rᵀ R_c Ω̇_c)
    e_R = ½ (R_cᵀ R - Rᵀ R_c)^∨,   e_Ω = Ω - Rᵀ R_c Ω_c.

Ω_c and Ω̇_c are computed exactly from R_c's first two derivatives, which need
ȧ and ä of the desired force: the jerk and snap of the reference and the
error's acceleration and jerk predicted by the model the law is designed for
(m ẍ = f R e3 - m g e3: no drag, no motor lag), as in the authors' group's
published implementation. The gains k_R, k_Ω may differ per body axis
(diagonal matrices), which is how they scale with the inertia.
"""

from __future__ import annotations

import math
from typing import NamedTuple

__all__ = ["GeometricCommand", "GeometricController", "LEE_2010", "scaled_gains"]

class Gains(NamedTuple):
    k_x: float  # N/m
    k_v: float  # N s/m
    k_R: tuple  # N m (per body axis)
    k_Omega: tuple  # N m s


class Published(NamedTuple):
    mass: float
    inertia: tuple
    gains: Gains


#: The paper's vehicle and gains: m = 4.34 kg, J = diag(0.0820, 0.0845, 0.1377) kg m²,
#: k_x = 16 m, k_v = 5.6 m, k_R = 8.81, k_Ω = 2.54.
LEE_2010 = Published(4.34, (0.0820, 0.0845, 0.1377), Gains(16.0 * 4.34, 5.6 * 4.34, (8.81,) * 3, (2.54,) * 3))


def scaled_gains(mass: float, inertia_diagonal) -> Gains:
    """The published gains scaled to another vehicle: k_x, k_v with the mass, k_R, k_Ω per axis with the inertia.

    That keeps the closed loops the paper tuned: k_x/m = 16 1/s², k_v/m = 5.6 1/s, and per body
    axis k_R/J_i = 8.81/J_Lee,i, k_Ω/J_i = 2.54/J_Lee,i.
    """
    m0, J0, g0 = LEE_2010
    ratio = [float(j) / j0 for j, j0 in zip(inertia_diagonal, J0)]
    return Gains(g0.k_x * mass / m0, g0.k_v * mass / m0, tuple(k * r for k, r in zip(g0.k_R, ratio)),
                 tuple(k * r for k, r in zip(g0.k_Omega, ratio)))


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _comb(*terms):
    """Σ c_k x_k over (c_k, x_k) pairs of a scalar and a 3-vector."""
    return tuple(sum(c * x[i] for c, x in terms) for i in range(3))


def _unit(a, a_dot, a_ddot):
    """u = a/|a| and its first two time derivatives."""
    n = math.sqrt(_dot(a, a))
    n3, n5 = n**3, n**5
    ad = _dot(a, a_dot)
    u = _comb((1.0 / n, a))
    u_dot = _comb((1.0 / n, a_dot), (-ad / n3, a))
    u_ddot = _comb((1.0 / n, a_ddot), (-2.0 * ad / n3, a_dot),
                   (-(_dot(a_dot, a_dot) + _dot(a, a_ddot)) / n3 + 3.0 * ad * ad / n5, a))
    return u, u_dot, u_ddot


def _columns_t_times(A, B):
    """Aᵀ B for 3x3 matrices given as three columns each: entry (i, j) = a_i · b_j."""
    return tuple(tuple(_dot(A[i], B[j]) for j in range(3)) for i in range(3))


class GeometricCommand(NamedTuple):
    thrust: float  # f / k_T, in the plant's thrust units
    torque: tuple  # M, body frame, N m
    position_error: tuple  # x - x_d, m
    attitude_error: float  # |e_R|
    angular_velocity_error: float  # |e_Ω|, rad/s


class GeometricController:
    """Lee, Leok and McClamroch's law for a vehicle of mass m (kg), inertia J (3x3, kg m²), thrust gain k_T."""

    def __init__(self, mass: float, inertia, k_T: float, gravity: float, gains: Gains):
        self.m = float(mass)
        self.J = tuple(tuple(float(x) for x in row) for row in inertia)
        self.k_T = float(k_T)
        self.g = float(gravity)
        self.k_x, self.k_v = float(gains.k_x), float(gains.k_v)
        self.k_R = tuple(float(x) for x in gains.k_R)
        self.k_Omega = tuple(float(x) for x in gains.k_Omega)
        for name, value in (("mass", self.m), ("k_T", self.k_T), ("gravity", self.g), ("k_x", self.k_x),
                            ("k_v", self.k_v)):
            if not value > 0.0:
                raise ValueError(f"{name} = {value!r} must be positive")
        if not all(k > 0.0 for k in self.k_R + self.k_Omega):
            raise ValueError(f"k_R = {self.k_R}, k_Omega = {self.k_Omega} must be positive")

    def compute(self, position, velocity, R, omega, reference) -> GeometricCommand:
        """R row-major (9 floats, body to world), omega body rates; reference a ReferenceSample."""
        m, g, kx, kv = self.m, self.g, self.k_x, self.k_v
        xd, vd, ad, jd, sd = reference[:5]
        psi, psi_dot, psi_ddot = reference.yaw, reference.yaw_rate, reference.yaw_acceleration
        e3 = (0.0, 0.0, 1.0)

        ex = tuple(position[i] - xd[i] for i in range(3))
        ev = tuple(velocity[i] - vd[i] for i in range(3))
        A = _comb((-kx, ex), (-kv, ev), (m * g, e3), (m, ad))
        b3 = (R[2], R[5], R[8])
        f = _dot(A, b3)
        # The error's acceleration and jerk as the model predicts them under this thrust.
        ea = _comb((f / m, b3), (-g, e3), (-1.0, ad))
        A_dot = _comb((-kx, ev), (-kv, ea), (m, jd))
        w = omega
        Wxe3 = (w[1], -w[0], 0.0)  # Ω × e3
        b3_dot = (R[0] * Wxe3[0] + R[1] * Wxe3[1], R[3] * Wxe3[0] + R[4] * Wxe3[1], R[6] * Wxe3[0] + R[7] * Wxe3[1])
        f_dot = _dot(A_dot, b3) + _dot(A, b3_dot)
        ej = _comb((f_dot / m, b3), (f / m, b3_dot), (-1.0, jd))
        A_ddot = _comb((-kx, ea), (-kv, ej), (m, sd))
        b3c, b3c_dot, b3c_ddot = _unit(A, A_dot, A_ddot)

        c, s = math.cos(psi), math.sin(psi)
        b1d = (c, s, 0.0)
        b1d_dot = (-psi_dot * s, psi_dot * c, 0.0)
        b1d_ddot = (-psi_ddot * s - psi_dot**2 * c, psi_ddot * c - psi_dot**2 * s, 0.0)
        C = _cross(b3c, b1d)
        C_dot = _comb((1.0, _cross(b3c_dot, b1d)), (1.0, _cross(b3c, b1d_dot)))
        C_ddot = _comb((1.0, _cross(b3c_ddot, b1d)), (2.0, _cross(b3c_dot, b1d_dot)), (1.0, _cross(b3c, b1d_ddot)))
        b2c, b2c_dot, b2c_ddot = _unit(C, C_dot, C_ddot)
        b1c = _cross(b2c, b3c)
        b1c_dot = _comb((1.0, _cross(b2c_dot, b3c)), (1.0, _cross(b2c, b3c_dot)))
        b1c_ddot = _comb((1.0, _cross(b2c_ddot, b3c)), (2.0, _cross(b2c_dot, b3c_dot)), (1.0, _cross(b2c, b3c_ddot)))
        Rc, Rc_dot, Rc_ddot = (b1c, b2c, b3c), (b1c_dot, b2c_dot, b3c_dot), (b1c_ddot, b2c_ddot, b3c_ddot)  # columns
        S1 = _columns_t_times(Rc, Rc_dot)  # R_cᵀ Ṙ_c = Ω̂_c
        Wc = (S1[2][1], S1[0][2], S1[1][0])
        S2 = _columns_t_times(Rc, Rc_ddot)  # R_cᵀ R̈_c = Ω̂_c² + (Ω̇_c)^
        # (Ω̂_c²)_ij = Ω_i Ω_j - |Ω|² δ_ij: its off-diagonal entries are symmetric, so the vee of S2 - Ω̂_c²
        Wc_dot = (S2[2][1] - Wc[2] * Wc[1], S2[0][2] - Wc[0] * Wc[2], S2[1][0] - Wc[1] * Wc[0])

        Rcols = ((R[0], R[3], R[6]), (R[1], R[4], R[7]), (R[2], R[5], R[8]))
        M1 = _columns_t_times(Rc, Rcols)  # R_cᵀ R
        # e_R = ½ (R_cᵀ R - Rᵀ R_c)^∨ = ½ (M1 - M1ᵀ)^∨
        eR = (0.5 * (M1[2][1] - M1[1][2]), 0.5 * (M1[0][2] - M1[2][0]), 0.5 * (M1[1][0] - M1[0][1]))
        # Rᵀ R_c x = M1ᵀ x
        Wc_body = tuple(M1[0][i] * Wc[0] + M1[1][i] * Wc[1] + M1[2][i] * Wc[2] for i in range(3))
        Wcd_body = tuple(M1[0][i] * Wc_dot[0] + M1[1][i] * Wc_dot[1] + M1[2][i] * Wc_dot[2] for i in range(3))
        eW = tuple(w[i] - Wc_body[i] for i in range(3))
        J = self.J
        Jw = tuple(_dot(J[i], w) for i in range(3))
        wxJw = _cross(w, Jw)
        y = _comb((1.0, _cross(w, Wc_body)), (-1.0, Wcd_body))
        Jy = tuple(_dot(J[i], y) for i in range(3))
        kR, kW = self.k_R, self.k_Omega
        M = tuple(-kR[i] * eR[i] - kW[i] * eW[i] + wxJw[i] - Jy[i] for i in range(3))
        return GeometricCommand(f / self.k_T, M, ex, math.sqrt(_dot(eR, eR)), math.sqrt(_dot(eW, eW)))
