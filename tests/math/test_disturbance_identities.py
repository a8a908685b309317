"""The law with estimated disturbances (docs/controller.md, section 9): the identities, by finite differences.

ĝ = g e3 + p̈_d - f(t) + δ(t) v_Q with f and δ the filtered estimates over m, smooth functions of
time with known derivatives (here polynomials in t; in the controller the filter states). Checked at
random states, both options, both saturation families, force and drag nonzero:

* ω̇d is the exact derivative of ωd along the nominal flow v̇ = a n - ĝ, and dV/dt = -W there;
* ωd does not depend on ω3;
* Ψ = ∂V/∂v (t, p, n, ω3 held) against fourth-order central differences of the whole V along
  e1, e2, e3, and Φ = Ψ·n;
* along a perturbed flow v̇ = a n - ĝ + ε (ε a random disturbance-estimate error), dV/dt = -W + Ψ·ε.
"""

import math

import numpy as np
import pytest

from thrust_propelled_cases import controllers, packed_states, tilted_path

EPS = np.finfo(float).eps
SCALES, VELOCITY_SCALES = [0.05, 0.5, 5.0, 50.0], [0.05, 0.5, 2.0, 8.0]


def estimate(t, c):
    """f(t) = f0 + f1 t + f2 t²/2 (m/s²) and δ(t) = δ0 + δ1 t + δ2 t²/2 (1/s), with their derivatives."""
    f0, f1, f2, d0, d1, d2 = c
    f = f0 + f1 * t + 0.5 * f2 * t * t
    return (tuple(f), tuple(f1 + f2 * t), tuple(f2)), d0 + d1 * t + 0.5 * d2 * t * t, d1 + d2 * t, d2


def random_estimate(rng, drag=True):
    f0 = rng.normal(size=3) * 0.8
    f1 = rng.normal(size=3) * 0.3
    f2 = rng.normal(size=3) * 0.3
    d0, d1, d2 = (rng.uniform(0.05, 0.5), rng.normal() * 0.05, rng.normal() * 0.05) if drag else (0.0, 0.0, 0.0)
    return (f0, f1, f2, d0, d1, d2)


def _floats(a) -> tuple:
    """A 3-vector as a tuple of Python floats: the law's arithmetic on numpy scalars is several times slower."""
    return tuple(np.asarray(a, dtype=float).tolist())


def evaluate(ctrl, t, x, c, drag=True, psi=True, phi=False):
    p, v, n, w3 = x[:3], x[3:6], x[6:9], x[9:12]
    vel, g, gd, gdd, acc = tilted_path(t)
    force, delta, delta_rate, delta_acceleration = estimate(t, c)
    force = tuple(_floats(f) for f in force)
    delta, delta_rate, delta_acceleration = float(delta), float(delta_rate), float(delta_acceleration)
    if drag:
        out = ctrl.evaluate(_floats(p), _floats(v), _floats(n), _floats(w3), _floats(g), _floats(gd), _floats(gdd),
                            phi, delta, _floats(v + vel), _floats(acc), delta_rate, delta_acceleration, force, psi)
    else:
        out = ctrl.evaluate(_floats(p), _floats(v), _floats(n), _floats(w3), _floats(g), _floats(gd), _floats(gdd),
                            phi, force=force, psi=psi)
    g_hat = np.array(g) - np.array(force[0]) + (delta * (v + vel) if drag else 0.0)
    return out, g_hat


def flow(ctrl, t, x, c, drag=True, error=(0.0, 0.0, 0.0)):
    """x = (p, v, n, ω3): v̇ = a n - ĝ + ε; the nominal flow when ε = 0."""
    out, g_hat = evaluate(ctrl, t, x, c, drag)
    v, n, w3 = x[3:6], x[6:9], x[9:12]
    dx = np.concatenate([v, out.a * n - g_hat + np.asarray(error), np.cross(w3, n), np.cross(n, out.alpha)])
    return dx, out


def states(seed, count=120):
    rng = np.random.default_rng(seed)
    for t, x in packed_states(rng, count, SCALES, VELOCITY_SCALES):
        yield rng, t, x


def step_along(ctrl, t, x, dx, h, c, drag, error=(0.0, 0.0, 0.0)):
    y = x + h * dx
    y[6:9] /= np.linalg.norm(y[6:9])  # stay on the state manifold: |n| = 1
    return flow(ctrl, t + h, y, c, drag, error)[1]


@pytest.mark.parametrize("drag", [True, False], ids=["force and drag", "force"])
@pytest.mark.parametrize("ctrl", list(controllers()))
def test_omega_d_dot_and_dV_dt_along_the_nominal_flow(ctrl, drag):
    checked, worst = 0, 0.0
    for rng, t, x in states(31 if drag else 32):
        c = random_estimate(rng, drag)
        dx, out = flow(ctrl, t, x, c, drag)
        if out.xi > 1.95 or out.T_star_norm < 0.5:  # near the singular attitude, or T* near 0: FD ill-conditioned
            continue
        h = 1e-5
        op, om = step_along(ctrl, t, x, dx, h, c, drag), step_along(ctrl, t, x, dx, -h, c, drag)
        dV = (op.V - om.V) / (2 * h)
        assert dV == pytest.approx(-out.W, rel=1e-5, abs=1e-6 * (1 + out.V)), (t, x)
        worst = max(worst, abs(dV + out.W) / (out.W + 1e-6 * (1 + out.V)))
        wd_fd = (np.array(op.omega_d) - np.array(om.omega_d)) / (2 * h)
        scale = 1 + np.abs(out.omega_d).max() + np.abs(out.omega_d_dot).max()
        assert np.allclose(out.omega_d_dot, wd_fd, rtol=1e-5, atol=1e-6 * scale), (t, x)
        assert out.W >= 0.0
        checked += 1
    assert checked > 90
    print(f"worst |dV/dt + W| / W = {worst:.2e} at {checked} states")


@pytest.mark.parametrize("ctrl", list(controllers()))
def test_omega_d_does_not_depend_on_omega3(ctrl):
    for rng, t, x in states(33, 40):
        c = random_estimate(rng)
        out, _ = evaluate(ctrl, t, x, c)
        y = x.copy()
        y[9:12] = rng.normal(size=3) * 5.0
        y[9:12] -= y[6:9] * (y[6:9] @ y[9:12])
        other, _ = evaluate(ctrl, t, y, c)
        assert np.allclose(out.omega_d, other.omega_d, rtol=1e-12, atol=1e-12)
        assert out.T_star_norm == other.T_star_norm


def central_difference(f, h):
    values = [f(k * h) for k in (-2, -1, 1, 2)]
    return (values[0] - 8.0 * values[1] + 8.0 * values[2] - values[3]) / (12.0 * h), max(map(abs, values))


@pytest.mark.parametrize("drag", [True, False], ids=["force and drag", "force"])
@pytest.mark.parametrize("ctrl", list(controllers()))
def test_psi_is_the_v_gradient_of_the_whole_V(ctrl, drag):
    """Ψ_j = d/dh V(t, p, v + h e_j, n, ω3) with the estimates held: V1, V_θ(ξ) and |e_ω|² all vary, and with
    the drag so does ĝ (through v_Q) and ĝ̇."""
    checked, worst = 0, 0.0
    for rng, t, x in states(34 if drag else 35, 150):
        c = random_estimate(rng, drag)
        out, _ = evaluate(ctrl, t, x, c, drag, psi=True, phi=True)
        if out.xi > 1.95 or out.T_star_norm < 0.5:
            continue
        assert out.phi == pytest.approx(np.dot(out.psi, x[6:9]), rel=1e-12, abs=1e-12 * (1 + abs(out.phi)))
        alone, _ = evaluate(ctrl, t, x, c, drag, psi=False, phi=True)  # Φ by its own sweep along n
        assert alone.phi == pytest.approx(out.phi, rel=1e-9, abs=1e-9 * (1 + abs(out.phi)))
        plain, _ = evaluate(ctrl, t, x, c, drag, psi=False)
        assert plain[:10] == out[:10] and plain.psi is None  # Ψ is extra: nothing else changes
        for j in range(3):
            def V(h):
                y = x.copy()
                y[3 + j] += h
                return evaluate(ctrl, t, y, c, drag, psi=False)[0].V

            h = 1e-4 * max(1.0, np.abs(x[3:6]).max())
            fd, magnitude = central_difference(V, h)
            tol = 1e-7 * (1.0 + abs(fd)) + 10.0 * EPS * magnitude / h
            assert abs(out.psi[j] - fd) <= tol, (t, x, j, out.psi[j], fd)
            worst = max(worst, abs(out.psi[j] - fd) / (1.0 + abs(fd)))
        checked += 1
    assert checked > 120
    print(f"worst |Ψ - finite difference| / (1 + |Ψ|) = {worst:.2e} at {checked} states")


@pytest.mark.parametrize("drag", [True, False], ids=["force and drag", "force"])
@pytest.mark.parametrize("ctrl", list(controllers()))
def test_dV_dt_is_minus_W_plus_psi_dot_the_estimate_error(ctrl, drag):
    """Along v̇ = a n - ĝ + ε: dV/dt = -W + Ψ·ε, ε the error of the estimates the command used."""
    checked = 0
    for rng, t, x in states(36 if drag else 37, 100):
        c = random_estimate(rng, drag)
        error = rng.normal(size=3) * rng.choice([0.1, 1.0, 3.0])
        dx, out = flow(ctrl, t, x, c, drag, error)
        if out.xi > 1.95 or out.T_star_norm < 0.5:
            continue
        psi, _ = evaluate(ctrl, t, x, c, drag, psi=True)
        h = 1e-5
        Vp = step_along(ctrl, t, x, dx, h, c, drag, error).V
        Vm = step_along(ctrl, t, x, dx, -h, c, drag, error).V
        dV = (Vp - Vm) / (2 * h)
        predicted = -out.W + float(np.dot(psi.psi, error))
        assert dV == pytest.approx(predicted, rel=1e-5, abs=1e-6 * (1 + out.V) + 10 * EPS * max(abs(Vp), abs(Vm)) / h)
        checked += 1
    assert checked > 70


def test_without_force_and_with_zero_drag_rate_the_drag_path_is_section_8s():
    """drag_rate = drag_acceleration = 0 and no force: the drag-compensated law of section 8, bit for bit."""
    ctrl = next(iter(controllers())).values[0]
    rng = np.random.default_rng(38)
    for _, t, x in states(38, 30):
        vel, g, gd, gdd, acc = tilted_path(t)
        args = (tuple(x[:3]), tuple(x[3:6]), tuple(x[6:9]), tuple(x[9:12]), tuple(g), tuple(gd), tuple(gdd))
        delta = rng.uniform(0.05, 0.5)
        a = ctrl.evaluate(*args, drag=delta, velocity=tuple(x[3:6] + vel), reference_acceleration=tuple(acc))
        b = ctrl.evaluate(*args, False, delta, tuple(x[3:6] + vel), tuple(acc), 0.0, 0.0, None, False)
        assert a == b
        assert math.isnan(a.phi) and a.psi is None
