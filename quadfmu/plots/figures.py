"""Figures of a closed-loop run: path and reference, errors, attitude and yaw, thrust and torque, rotors, and V.

Any result table works: the master's CSV (``plant.position[1]``), fmpy's
container CSV (``position[1]``, no component) and ecos's (``plant::position[1]``):
columns are looked up by each spelling, and panels whose columns are absent
are left out.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import QuadfmuError
from ..files import atomic_output

__all__ = ["ColumnError", "columns_of", "margins_in_inches", "plot_result"]


class ColumnError(QuadfmuError):
    """A column every plot needs is absent; ``column`` names it."""

    def __init__(self, column: str):
        super().__init__(f"the result lacks the column {column!r}")
        self.column = column


class columns_of:
    """Look up a component's variable in a result table under the spellings engines use."""

    def __init__(self, result, controller: str = "controller.", plant: str = "plant."):
        self.result = result
        self.names = set(result.dtype.names if hasattr(result, "dtype") else result.keys())
        self.prefixes = {"controller": controller, "plant": plant}

    def find(self, component: str, name: str):
        prefix = self.prefixes[component]
        for candidate in (f"{prefix}{name}", f"{prefix.rstrip('.')}::{name}", name):
            if candidate in self.names:
                return np.asarray(self.result[candidate], dtype=float)
        return None

    def need(self, component: str, name: str):
        column = self.find(component, name)
        if column is None:
            raise ColumnError(f"{self.prefixes[component]}{name}")
        return column

    def vector(self, component: str, name: str, n: int = 3, need: bool = False):
        columns = [(self.need if need else self.find)(component, f"{name}[{k}]") for k in range(1, n + 1)]
        return None if any(c is None for c in columns) else np.column_stack(columns)


def margins_in_inches(fig, left, right, bottom, top, wspace=0.0, hspace=0.0) -> None:
    """Fixed margins, in inches, for a figure of known shape: tight_layout measures every label before the draw,
    which costs about a third of the time of a plot."""
    width, height = fig.get_size_inches()
    fig.subplots_adjust(left=left / width, right=1 - right / width, bottom=bottom / height, top=1 - top / height,
                        wspace=wspace, hspace=hspace)


def plot_result(result, path, title: str = "", controller: str = "controller.", plant: str = "plant.",
                verdict=None) -> Path:
    """Write a PNG of the run; ``verdict`` (a certificate Verdict) titles the V panel, if given."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    c = columns_of(result, controller, plant)
    if "time" not in c.names:
        raise ColumnError("time")
    t = np.asarray(result["time"], dtype=float)
    position = c.vector("plant", "position", need=True)
    error = c.vector("controller", "position_error", need=True)
    reference = c.vector("controller", "position_reference")
    if reference is None:
        reference = position - error
    V = c.need("controller", "lyapunov")
    thrust = c.need("controller", "thrust")
    euler = c.vector("plant", "euler")
    yaw_error = c.find("controller", "yaw_error")
    rotors = c.vector("plant", "rotor_speed", 4)
    with_rotors = rotors is not None and np.any(rotors != 0.0)

    panels = 4 + (euler is not None or yaw_error is not None) + with_rotors
    rows = (panels + 1) // 2
    fig = plt.figure(figsize=(12, 4.2 * rows))
    margins_in_inches(fig, 0.75, 0.75, 0.55, 0.75 if title else 0.45, wspace=0.42, hspace=0.4)
    if title:
        fig.suptitle(title)
    slot = iter(range(1, 2 * rows + 1))

    ax = fig.add_subplot(rows, 2, next(slot), projection="3d")
    ax.plot(*position.T, "C0", lw=1.5, label="vehicle", zorder=1)
    if np.ptp(reference, axis=0).max() < 1e-9:  # a hover point: a marker, not an invisible line
        ax.scatter(*reference[0], color="k", marker="*", s=120, label="reference (hover point)", zorder=3)
    else:
        ax.plot(*reference.T, color="k", ls="--", lw=1.2, label="reference", zorder=3)
    ax.scatter(*position[0], color="C3", s=20, label="start")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.legend(loc="upper left", fontsize="small")
    ax.set_title("path")

    ax = fig.add_subplot(rows, 2, next(slot))
    for k, label in enumerate("xyz"):
        ax.plot(t, error[:, k], label=label)
    ax.plot(t, np.linalg.norm(error, axis=1), "k", lw=1, label="|e|")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("position error [m]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")

    ax = fig.add_subplot(rows, 2, next(slot))
    ax.plot(t, thrust, "k", label="thrust")
    if np.any(thrust < 0):
        ax.fill_between(t, thrust, 0.0, where=thrust < 0, color="C3", alpha=0.3,
                        label="negative: needs reversible thrust")
    bound = c.find("controller", "thrust_bound")
    if bound is not None and bound[-1] > 0:
        ax.axhline(bound[-1], color="k", ls=":", lw=1, label="design bound")
    applied = c.find("plant", "applied_thrust")
    if applied is not None and with_rotors:
        ax.plot(t, applied, "C1", lw=1, label="applied by the rotors")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("thrust [N]")
    ax.grid(True, alpha=0.3)
    torque = c.vector("controller", "torque")
    lines = ax.get_legend_handles_labels()
    if torque is not None:
        twin = ax.twinx()
        for k in range(3):
            twin.plot(t, torque[:, k], lw=0.8, label=f"torque[{k + 1}]")
        twin.set_ylabel("torque [N m]")
        more = twin.get_legend_handles_labels()
        lines = (lines[0] + more[0], lines[1] + more[1])
    ax.legend(*lines, fontsize="small", loc="upper right")

    ax = fig.add_subplot(rows, 2, next(slot))
    positive = V > 0
    ax.semilogy(t[positive], V[positive], "C2")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("Lyapunov function V")
    if verdict is None:
        ax.set_title("V at the recorded rows")
    elif verdict.estimating:
        ax.set_title("V with estimates: dV/dt = -W + Psi.eps, V "
                     f"{'non-increasing' if verdict.holds else 'rose'} ({verdict.steps} steps checked;\n"
                     f"{'; '.join(verdict.estimated)})", fontsize="small")
    elif verdict.inside:
        ax.set_title(f"V: the certificate {'holds' if verdict.holds else 'is VIOLATED'} "
                     f"({verdict.steps} steps checked)")
    else:
        ax.set_title("V: a diagnostic, not a certificate (outside the certified model:\n"
                     f"{'; '.join(verdict.departures)})", fontsize="small")
    ax.grid(True, which="both", alpha=0.3)

    if euler is not None or yaw_error is not None:
        ax = fig.add_subplot(rows, 2, next(slot))
        if euler is not None:
            for k, label in enumerate(("roll", "pitch", "yaw")):
                angle = np.unwrap(euler[:, k]) if k == 2 else euler[:, k]  # yaw past 180 degrees turns on
                ax.plot(t, np.degrees(angle), lw=1, label=label)
        if yaw_error is not None:
            ax.plot(t, np.degrees(yaw_error), "k--", lw=1, label="yaw error (about the thrust axis)")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("angle [deg]")
        ax.set_title("attitude (ZYX Euler) and yaw error")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small")

    if with_rotors:
        ax = fig.add_subplot(rows, 2, next(slot))
        for k in range(4):
            ax.plot(t, rotors[:, k], lw=1, label=f"rotor {k + 1}")
        limits = c.find("plant", "actuators_at_limit")
        if limits is not None and np.any(limits > 0):
            ax.fill_between(t, 0, 1, where=limits > 0, transform=ax.get_xaxis_transform(), color="C3", alpha=0.15,
                            label="a rotor command at a limit")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("rotor speed [rad/s]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small")

    path = Path(path)
    with atomic_output(path) as partial:
        fig.savefig(partial, dpi=100, format=path.suffix.lower().lstrip(".") or "png")
    plt.close(fig)
    return path
