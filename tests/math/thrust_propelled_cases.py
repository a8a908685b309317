"""What the thrust-propelled law's tests share: the four controllers (both options, both saturation
families) and a tilted, two-frequency reference path with its derivatives."""

import math

import numpy as np
import pytest

from fmu_controller.double_integrator import make_law
from fmu_controller.saturation import make_saturation
from fmu_controller.thrust_propelled import ThrustPropelledController

G = 9.81


def controllers():
    for option in (1, 2):
        for kind in ("sqrt", "tanh"):
            sigma = make_saturation(kind, 1.0, 1.2)
            rho = make_saturation(kind, 2.0, 2.0)
            law = make_law(option, sigma, rho, beta=0.5, k_sigma=0.8)
            yield pytest.param(ThrustPropelledController(law, 2.0, 3.0, 4.0, 0.5), id=f"option{option}-{kind}")


def tilted_path(t):
    """p_d = (0.8 cos w1 t, 0.5 sin w2 t, 0.3 sin w1 t): v_d, g e3 + p̈_d, jerk, snap and p̈_d (arrays)."""
    w1, w2 = 0.7, 1.3
    vel = np.array([-0.8 * w1 * math.sin(w1 * t), 0.5 * w2 * math.cos(w2 * t), 0.3 * w1 * math.cos(w1 * t)])
    acc = np.array([-0.8 * w1**2 * math.cos(w1 * t), -0.5 * w2**2 * math.sin(w2 * t), -0.3 * w1**2 * math.sin(w1 * t)])
    jerk = np.array([0.8 * w1**3 * math.sin(w1 * t), -0.5 * w2**3 * math.cos(w2 * t), -0.3 * w1**3 * math.cos(w1 * t)])
    snap = np.array([0.8 * w1**4 * math.cos(w1 * t), 0.5 * w2**4 * math.sin(w2 * t), 0.3 * w1**4 * math.sin(w1 * t)])
    return vel, acc + [0.0, 0.0, G], jerk, snap, acc


def random_states(rng, count, scales, velocity_scales=None):
    """(t, p, v, n, ω3): unit n, ω3 ⊥ n, position errors of the sizes ``scales`` and velocity errors of
    ``velocity_scales`` (default: the position's)."""
    for _ in range(count):
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        w3 = rng.normal(size=3) * rng.choice([0.3, 3.0])
        w3 -= n * (n @ w3)
        p_scale = rng.choice(scales)
        v_scale = rng.choice(velocity_scales) if velocity_scales is not None else p_scale
        yield rng.uniform(0, 10), rng.normal(size=3) * p_scale, rng.normal(size=3) * v_scale, n, w3


def packed_states(rng, count, scales, velocity_scales=None):
    """The same as (t, x) with x = (p, v, n, ω3) in one array."""
    for t, p, v, n, w3 in random_states(rng, count, scales, velocity_scales):
        yield t, np.concatenate([p, v, n, w3])
