"""The rigid body's rotational equations in plain floats, for the tests' own integrators of the closed loop.

Ṙ = R [ω]× and ω̇ = J⁻¹(τ - ω × Jω). The loops call these tens of thousands of times per flight; on 3-vectors
numpy's per-call overhead (np.cross alone takes tens of microseconds) costs more than the arithmetic, so the
state is read once as a list of floats and the rates are written out by hand.
"""

from __future__ import annotations

import numpy as np


def matrix(J) -> tuple[tuple[float, ...], ...]:
    """A 3 x 3 array as a tuple of rows of floats."""
    return tuple(tuple(float(J[i][j]) for j in range(3)) for i in range(3))


def inertia_and_inverse(inertia) -> tuple[tuple, tuple]:
    """(J, J⁻¹) as matrix() gives them, for angular_acceleration."""
    return matrix(inertia), matrix(np.linalg.inv(np.array(inertia, dtype=float)))


def rotation_rate(R, w) -> list[float]:
    """Ṙ = R [ω]×, row by row, for R given as its 9 entries row-major."""
    w0, w1, w2 = w
    out = []
    for i in range(3):
        r0, r1, r2 = R[3 * i], R[3 * i + 1], R[3 * i + 2]
        out += (r1 * w2 - r2 * w1, r2 * w0 - r0 * w2, r0 * w1 - r1 * w0)
    return out


def angular_acceleration(J, J_inv, w, torque) -> list[float]:
    """ω̇ = J⁻¹(τ - ω × Jω) with J and J⁻¹ given by matrix()."""
    w0, w1, w2 = w
    h0 = J[0][0] * w0 + J[0][1] * w1 + J[0][2] * w2
    h1 = J[1][0] * w0 + J[1][1] * w1 + J[1][2] * w2
    h2 = J[2][0] * w0 + J[2][1] * w1 + J[2][2] * w2
    m0 = torque[0] - (w1 * h2 - w2 * h1)
    m1 = torque[1] - (w2 * h0 - w0 * h2)
    m2 = torque[2] - (w0 * h1 - w1 * h0)
    return [J_inv[i][0] * m0 + J_inv[i][1] * m1 + J_inv[i][2] * m2 for i in range(3)]
