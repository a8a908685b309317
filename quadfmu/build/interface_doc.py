"""Markdown tables of the FMUs' variables, generated from the adapters' own declarations.

    python -m quadfmu.build.interface_doc

The README's interface sections are this output; a test checks they agree.
"""

from __future__ import annotations

import re
import sys

__all__ = ["interface_tables"]

_CAUSALITY_ORDER = {"input": 0, "output": 1, "parameter": 2}


def _collapse(variables):
    """Group x[1], x[2], x[3] (and x[i,j]) into one row x[1..3] / x[i,j]."""
    rows: dict[str, list] = {}
    for v in variables:
        base = re.sub(r"\[[0-9,]+\]$", "", v.name)
        key = (v.causality, base)
        rows.setdefault(key, []).append(v)
    out = []
    for (causality, base), group in rows.items():
        first = group[0]
        if len(group) == 1:
            name = first.name
        elif "," in first.name:
            name = f"{base}[i,j]"
        else:
            name = f"{base}[1..{len(group)}]"
        description = re.sub(r"(, [xyz]$)|(, row \d+, column \d+$)", "", first.description)
        out.append((causality, name, first.kind, first.unit or "", description))
    return sorted(out, key=lambda r: _CAUSALITY_ORDER[r[0]])


def interface_tables() -> str:
    # The tables are the adapters' own declarations (importing them needs pythonfmu).
    from fmu_controller.fmu import QuadrotorController
    from fmu_plant.fmu import QuadrotorPlant

    parts = []
    for title, slave in (("QuadrotorController.fmu", QuadrotorController), ("QuadrotorPlant.fmu", QuadrotorPlant)):
        flat = slave.VARIABLES
        parts.append(f"#### {title}\n\n| causality | name | type | unit | meaning |\n| --- | --- | --- | --- | --- |")
        for causality, name, kind, unit, description in _collapse(flat):
            description = description.replace("|", "\\|")
            parts.append(f"| {causality} | `{name}` | {kind} | {unit} | {description} |")
        parts.append("")
    return "\n".join(parts)


if __name__ == "__main__":
    sys.stdout.write(interface_tables())
