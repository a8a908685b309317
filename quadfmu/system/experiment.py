"""The default experiment of the system: written into both FMUs, the SSD and the container, used by every run."""

from __future__ import annotations

from typing import NamedTuple

__all__ = ["DEFAULT_EXPERIMENT", "Experiment"]


class Experiment(NamedTuple):
    start: float  # s
    stop: float  # s
    step: float  # s, the communication step


DEFAULT_EXPERIMENT = Experiment(start=0.0, stop=20.0, step=0.001)
