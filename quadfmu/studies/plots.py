"""Figures of a closed-loop run: path vs reference, position error, thrust and torque, and V (log scale)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..system.names import XYZ

__all__ = ["plot_result"]


def plot_result(result, path, title: str = "", controller: str = "controller.", plant: str = "plant.") -> Path:
    """Write a PNG with the four panels that show the certificate at work."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.asarray(result["time"])
    position = np.column_stack([result[f"{plant}position[{k}]"] for k in XYZ])
    reference = np.column_stack([result[f"{controller}position_reference[{k}]"] for k in XYZ])
    error = np.column_stack([result[f"{controller}position_error[{k}]"] for k in XYZ])
    V = np.asarray(result[f"{controller}lyapunov"])

    fig = plt.figure(figsize=(12, 9))
    if title:
        fig.suptitle(title)
    ax = fig.add_subplot(2, 2, 1, projection="3d")
    ax.plot(*reference.T, "k--", lw=1, label="reference")
    ax.plot(*position.T, "C0", lw=1.5, label="vehicle")
    ax.scatter(*position[0], color="C3", s=20, label="start")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.legend(loc="upper left", fontsize="small")
    ax.set_title("path")

    ax = fig.add_subplot(2, 2, 2)
    for k, label in enumerate("xyz"):
        ax.plot(t, error[:, k], label=label)
    ax.plot(t, np.linalg.norm(error, axis=1), "k", lw=1, label="|e|")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("position error [m]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")

    ax = fig.add_subplot(2, 2, 3)
    ax.plot(t, result[f"{controller}thrust"], "k", label="thrust")
    bound = np.asarray(result[f"{controller}thrust_bound"])
    if bound[-1] > 0:
        ax.axhline(bound[-1], color="k", ls=":", lw=1, label="design bound")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("thrust [N]")
    ax.grid(True, alpha=0.3)
    twin = ax.twinx()
    for k in XYZ:
        twin.plot(t, result[f"{controller}torque[{k}]"], lw=0.8, label=f"torque[{k}]")
    twin.set_ylabel("torque [N m]")
    lines = ax.get_legend_handles_labels()
    more = twin.get_legend_handles_labels()
    ax.legend(lines[0] + more[0], lines[1] + more[1], fontsize="small", loc="upper right")

    ax = fig.add_subplot(2, 2, 4)
    positive = V > 0
    ax.semilogy(t[positive], V[positive], "C2")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("Lyapunov function V")
    ax.set_title("V, sampled at the communication points: the certificate")
    ax.grid(True, which="both", alpha=0.3)

    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
