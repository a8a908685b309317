"""One run of an SSP archive through the master, every step recorded: the reference other hosts are compared with."""

from __future__ import annotations

import numpy as np

from ..system import open_system
from .master import Master
from .recorders import ArrayRecorder

__all__ = ["run_archive"]


def run_archive(ssp, *, stop_time: float, step: float, record, parameter_sets=None,
                order: str = "sequential") -> np.ndarray:
    """Rows (time, *record) of every step from the start time to ``stop_time``, as an (n + 1, 1 + len(record))
    array; ``parameter_sets`` as for ``quadfmu simulate --parameter-set`` (default: the sets the SSD binds)."""
    with open_system(ssp) as files, Master(files.system, files.fmus, order=order) as master:
        recorder = ArrayRecorder()
        master.run(files.parameters(parameter_sets), stop_time=stop_time, step=step, record=record,
                   recorders=[recorder])
    return np.array(recorder.rows)
