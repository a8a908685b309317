"""The engine: the master, the one loop that steps the system (sequential or Jacobi, reset, record)."""

from .archive_run import run_archive
from .master import MAX_STEPS, ORDERS, Master, RunOutcome, SimulationError, StepGrid, step_grid
from .recorders import ArrayRecorder, CsvRecorder, Recorder, ResultFileError, read_results

__all__ = ["ArrayRecorder", "CsvRecorder", "MAX_STEPS", "ORDERS", "Master", "Recorder", "ResultFileError", "RunOutcome",
           "SimulationError", "StepGrid", "read_results", "run_archive", "step_grid"]
