"""The plant as an FMI 2.0 co-simulation slave (pythonfmu): the only FMI code of ``fmu_plant``.

The dynamics in the parent package know nothing of FMI; this subpackage
declares the variables and maps FMI calls onto them. ``plumbing`` is the
shared slave base, copied into each FMU by the build.
"""

from .adapter import QuadrotorPlant

__all__ = ["QuadrotorPlant"]
