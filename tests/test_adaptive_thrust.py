"""Unknown thrust scale ϑ = m/k_T (docs/controller.md, section 6): Φ = ∂V/∂v · n against central
differences of the whole V, the estimator and its projection, and closed loops on mismatched plants."""

import math

import numpy as np
import pytest

from fmu_controller.double_integrator import make_law
from fmu_controller.saturation import make_saturation
from fmu_controller.thrust_propelled import ThrustPropelledController

EPS = np.finfo(float).eps
G = 9.81


def core_controllers():
    for option in (1, 2):
        for kind in ("sqrt", "tanh"):
            sigma = make_saturation(kind, 1.0, 1.2)
            rho = make_saturation(kind, 2.0, 2.0)
            law = make_law(option, sigma, rho, beta=0.5, k_sigma=0.8)
            yield pytest.param(ThrustPropelledController(law, 2.0, 3.0, 4.0, 0.5), id=f"option{option}-{kind}")


def reference(t):
    """g(t) = g e3 + p̈_d and its two derivatives for a tilted, two-frequency path."""
    w1, w2 = 0.7, 1.3
    acc = np.array([-0.8 * w1**2 * math.cos(w1 * t), -0.5 * w2**2 * math.sin(w2 * t), -0.3 * w1**2 * math.sin(w1 * t)])
    jerk = np.array([0.8 * w1**3 * math.sin(w1 * t), -0.5 * w2**3 * math.cos(w2 * t), -0.3 * w1**3 * math.cos(w1 * t)])
    snap = np.array([0.8 * w1**4 * math.cos(w1 * t), 0.5 * w2**4 * math.sin(w2 * t), 0.3 * w1**4 * math.sin(w1 * t)])
    return tuple(acc + [0.0, 0.0, G]), tuple(jerk), tuple(snap)


def random_states(rng, count):
    """(t, p, v, n, ω3): unit n, ω3 ⊥ n, errors from centimetres to tens of metres."""
    for _ in range(count):
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        w3 = rng.normal(size=3) * rng.choice([0.3, 3.0])
        w3 -= n * (n @ w3)
        scale = rng.choice([0.05, 0.5, 5.0, 50.0])
        yield rng.uniform(0, 10), rng.normal(size=3) * scale, rng.normal(size=3) * scale, n, w3


def central_difference(f, h):
    """Fourth-order central difference of f at 0 with step h, and the size of f around it."""
    values = [f(k * h) for k in (-2, -1, 1, 2)]
    return (values[0] - 8.0 * values[1] + 8.0 * values[2] - values[3]) / (12.0 * h), max(map(abs, values))


@pytest.mark.parametrize("ctrl", list(core_controllers()))
def test_phi_is_the_v_derivative_of_the_whole_V_along_n(ctrl):
    """Φ = d/dh V(t, p, v + h n, n, ω3) at h = 0: V1, V_θ(ξ) and |e_ω|² all vary (ωd depends on v)."""
    rng = np.random.default_rng(12)
    checked = 0
    worst = 0.0
    for t, p, v, n, w3 in random_states(rng, 400):
        g, g_dot, g_ddot = reference(t)
        args = (tuple(p), tuple(v), tuple(n), tuple(w3), g, g_dot, g_ddot)
        out = ctrl.evaluate(*args, phi=True)
        if out.xi > 1.95:  # too close to the one singular attitude for a finite-difference check
            continue
        plain = ctrl.evaluate(*args)
        assert math.isnan(plain.phi) and plain[:10] == out[:10]  # Φ is extra: nothing else changes

        def V(h):
            return ctrl.evaluate(tuple(p), tuple(v + h * n), tuple(n), tuple(w3), g, g_dot, g_ddot).V

        h = 1e-4 * max(1.0, np.abs(v).max())
        fd, magnitude = central_difference(V, h)
        # truncation O(h⁴) plus round-off ~ eps |V| / h
        tol = 1e-7 * (1.0 + abs(fd)) + 10.0 * EPS * magnitude / h
        assert abs(out.phi - fd) <= tol, (t, p, v, n, w3, out.phi, fd)
        worst = max(worst, abs(out.phi - fd) / (1.0 + abs(fd)))
        checked += 1
    assert checked > 350
    print(f"worst |Φ - finite difference| / (1 + |Φ|) = {worst:.2e}")
