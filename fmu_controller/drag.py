"""Known linear drag in the controller's model (docs/controller.md, section 8).

The plant's drag force is -R diag(d) Rᵀ v_Q (body-frame coefficients d, N s/m,
v_Q the vehicle's velocity). With d1 = d2 it is -d1 v_Q - (d3 - d1) n nᵀv_Q,
a function of the thrust direction n alone. The controller cancels the part
along n through the thrust, T = (m a + (d3 - d1) nᵀv_Q)/k_T, and moves the
isotropic part into the thrust-propelled law: g̃ = g e3 + p̈_d + δ v_Q,
δ = d1/m. The error dynamics are then v̇ = a n - g̃, section 4's with g̃ for g.

g̃ depends on the state, so T* = g̃ + u stays away from zero, and the thrust
below its bound, only on a region of speeds |v_Q| < v_c (:func:`speed_limit`);
every state with V below :func:`invariant_level` stays in it for all time.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from .errors import ParameterError, require_finite

__all__ = ["DRAG_MAX", "DragRegion", "invariant_level", "validate_drag"]

DRAG_MAX = 1e6  # N s/m, the plant's own limit on its drag coefficients
# drag[1] and drag[2] must agree to this relative tolerance (the same number typed twice)
_SYMMETRY_TOLERANCE = 1e-9


class DragRegion(NamedTuple):
    """Where the drag-compensated certificate holds: |v_Q| < speed_limit (m/s)."""

    speed_limit: float  # v_c = min(feasibility_speed, thrust_speed)
    feasibility_speed: float  # (inf|g e3 + p̈_d| - sup|u|)/δ: |T*| > 0 below it
    thrust_speed: float  # the speed at which the thrust bound reaches the thrust limit (inf: no limit)
    reference_speed: float  # sup_t |ṗ_d(t)|, which must be below speed_limit
    level: float  # V̄: every state with V < V̄ stays in the region (0 when the bound gives none)


def validate_drag(drag) -> tuple[float, float, float]:
    """(d1, d2, d3), each finite and in [0, DRAG_MAX]; d1 = d2; d1 > 0 if d3 > 0. ParameterError names drag[k]."""
    try:
        items = list(drag)
    except TypeError:
        raise ParameterError(f"drag = {drag!r} must be three numbers (body x, y, z)", "drag", drag) from None
    if len(items) != 3:
        raise ParameterError(f"drag = {drag!r} must be three numbers (body x, y, z)", "drag", drag)
    d = tuple(require_finite(f"drag[{k}]", x) for k, x in enumerate(items, 1))
    for k, x in enumerate(d, 1):
        if not 0.0 <= x <= DRAG_MAX:
            raise ParameterError(f"drag[{k}] = {x!r} N s/m must lie in [0, {DRAG_MAX:g}]", f"drag[{k}]", x)
    if abs(d[0] - d[1]) > _SYMMETRY_TOLERANCE * max(d[0], d[1]):
        raise ParameterError(
            f"drag[1] = {d[0]!r} and drag[2] = {d[1]!r} N s/m differ: the compensated law needs a drag that "
            "depends on the thrust direction alone (equal coefficients along body x and y); with unequal ones "
            "it would depend on the yaw, which the certificate does not cover", "drag[2]", d[1])
    if d[2] > 0.0 and d[0] == 0.0:
        raise ParameterError(
            f"drag[3] = {d[2]!r} N s/m with drag[1] = drag[2] = 0: the thrust that cancels a drag along the thrust "
            "axis alone grows with the speed without a bound the controller could state; give the body x and y "
            "coefficients too", "drag[3]", d[2])
    return d


def invariant_level(law, speed_limit: float, reference_speed: float) -> float:
    """V̄ such that every state with V < V̄ has |v_Q| < speed_limit for all later time, or 0 if there is none.

    V ≥ V1 bounds the velocity error: Option 2, V1 ≥ σ̄'|v|²/2 - 3 β σ̄ ϱ̄; Option 1,
    |v| ≤ √3 σ̄ + sqrt(2 V1) (docs/controller.md, section 8). With |v_Q| ≤ |v| + sup|ṗ_d| and V
    non-increasing while the state is in the region, a trajectory that starts below V̄ never reaches
    its boundary.
    """
    margin = speed_limit - reference_speed
    if not margin > 0.0 or math.isinf(margin):
        return 0.0 if not margin > 0.0 else math.inf
    sigma = law.sigma
    if law.option == 2:
        return max(0.0, 0.5 * sigma.slope * margin * margin - 3.0 * law.beta * sigma.bound * law.rho.bound)
    room = margin - math.sqrt(3.0) * sigma.bound
    return 0.5 * room * room if room > 0.0 else 0.0
