"""The controller as an FMI 2.0 co-simulation slave (pythonfmu): the only FMI code of ``fmu_controller``.

The control law in the parent package knows nothing of FMI; this subpackage
declares the variables and maps FMI calls onto it. ``plumbing`` is the shared
slave base, copied into each FMU by the build.
"""

from .adapter import QuadrotorController

__all__ = ["QuadrotorController"]
