"""Scenarios (package data ``quadfmu/system/data/scenarios.toml``): the reference each parameter set selects."""

from __future__ import annotations

import tomllib
from importlib import resources

from .vehicles import DEFAULT_VEHICLE, DataError, fmu_parameters, load_vehicle

__all__ = ["scenario_names", "scenario_parameters"]


def _scenarios() -> dict:
    text = resources.files(__package__).joinpath("data", "scenarios.toml").read_text(encoding="utf-8")
    return tomllib.loads(text)


def scenario_names() -> list[str]:
    return list(_scenarios())


def scenario_parameters(scenario: str) -> dict:
    """Bare controller parameter name -> value of a scenario: every trajectory* parameter."""
    scenarios = _scenarios()
    if scenario not in scenarios:
        raise DataError(f"no scenario {scenario!r} (known: {', '.join(scenarios)})")
    controller = load_vehicle(DEFAULT_VEHICLE)["controller"]
    table = {k: v for k, v in controller.items() if k.startswith("trajectory")} | scenarios[scenario]
    return fmu_parameters({"vehicle": {}, "controller": table}, "controller")
