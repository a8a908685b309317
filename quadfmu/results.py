"""Read a result file of ``quadfmu simulate`` (or of fmpy's container, or of ecos) for your own analysis.

    >>> from quadfmu import results
    >>> run = results.load("results/simulation.csv")
    >>> run["plant.position[1]"][-1], run["time"][-1]

The CSV quotes the names that hold a comma (``"plant.R[1,2]"``), which
``numpy.genfromtxt(names=True)`` cannot read; this loader can. It returns a
NumPy structured array, one field per column in the file's order, or a pandas
DataFrame when pandas is installed and ``pandas`` is not False.
"""

from __future__ import annotations

import numpy as np

from .engine import read_results

__all__ = ["load"]


def load(path, *, pandas: bool | None = None):
    """The result file at ``path``: a structured array (or a pandas DataFrame); ResultFileError if it is not one."""
    columns = read_results(path)
    if pandas is not False:
        try:
            import pandas as pd
        except ImportError:
            if pandas:
                raise
        else:
            return pd.DataFrame(columns)
    names = list(columns)
    return np.rec.fromarrays([columns[n] for n in names], dtype=[(n, float) for n in names])
