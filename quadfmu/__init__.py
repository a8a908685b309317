"""quadfmu: build, co-simulate and study the quadrotor controller and plant FMUs.

The host side, in layers that import only downward (the contract is in
``pyproject.toml``, checked by the tests)::

    quadfmu.cli                          command line: argparse and exit codes
    quadfmu.build | quadfmu.studies      FMUs, SSP, container | sweeps, metrics, reports, plots
    quadfmu.engine                       the master: the one loop that steps the system
    quadfmu.system                       vehicles, scenarios, parameter sets, SSP read and write
    quadfmu.fmi                          fmpy instances and ports
    quadfmu.errors                       the base of every error this package raises
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("quadrotor-fmu")
except PackageNotFoundError:  # a source tree that is not installed
    __version__ = "0+unknown"

__all__ = ["__version__"]
