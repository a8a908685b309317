"""The FMI plumbing this FMU adapter imports, as ``from .plumbing import ...``.

In the source tree and the installed package this re-exports ``quadfmu_slave``.
The FMU build replaces this folder by a plain copy of ``quadfmu_slave``, so
that each FMU carries its own copy under a name no other FMU uses.
"""

from quadfmu_slave import *  # noqa: F401,F403
from quadfmu_slave import __all__  # noqa: F401
