"""The base class of the project's pythonfmu slaves.

What the base class gives a slave:

* variables declared once from a table, with units and descriptions for the
  model description, and one flat value store indexed by value reference,
  read and written by list indexing (pythonfmu's per-variable getters cost
  several times more per call);
* no exception ever leaves the slave: pythonfmu 0.7.0 turns one into
  fmi2Fatal and leaves the instance unsafe to touch. A failure is logged at
  error status with a message naming the variable and value, and the step
  (or the next step, for a failure outside ``doStep``) returns fmi2Discard,
  the only non-OK status a Python slave can produce;
* outputs computed in initialization mode whenever a host reads them, so
  that hosts that exchange values during initialization (libcosim, fmpy's
  container) propagate real values;
* FMU state as the value store plus whatever the subclass keeps (integrator
  memory, ...), serialized as tagged JSON, so that restore is bit-identical.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Causality, Fmi2Status, Fmi2Variability
from pythonfmu.variables import Boolean, Integer, Real, String

from .variables import Var

__all__ = ["ENTRY_NAMESPACES", "FmiSlave", "SlaveError"]

# References to the namespace of the FMU's entry script, held for pythonfmu (see quadfmu.build.fmus).
ENTRY_NAMESPACES: list = []

_KINDS = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}
_CAUSALITY = {"input": Fmi2Causality.input, "output": Fmi2Causality.output, "parameter": Fmi2Causality.parameter}
_VARIABILITY = {"continuous": Fmi2Variability.continuous, "discrete": Fmi2Variability.discrete,
                "fixed": Fmi2Variability.fixed, "tunable": Fmi2Variability.tunable}


def _tagged(obj):
    if isinstance(obj, tuple):
        return {"tuple": [_tagged(x) for x in obj]}
    if isinstance(obj, (set, frozenset)):
        return {"set": sorted(_tagged(x) for x in obj)}
    if isinstance(obj, list):
        return [_tagged(x) for x in obj]
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    raise TypeError(f"cannot serialize a {type(obj).__name__} in the FMU state")


def _untagged(obj):
    if isinstance(obj, dict):
        if "tuple" in obj:
            return tuple(_untagged(x) for x in obj["tuple"])
        if "set" in obj:
            return frozenset(_untagged(x) for x in obj["set"])
        raise ValueError("not an FMU state of this FMU")
    if isinstance(obj, list):
        return [_untagged(x) for x in obj]
    return obj


class SlaveError(Exception):
    """A failure the slave reports through the FMI status (message names the variable and value)."""


class FmiSlave(Fmi2Slave):
    """Base of the project's slaves. Subclasses set VARIABLES and implement the hooks below.

    Hooks: ``configure()`` (build the math objects from the parameters; raise
    on bad ones), ``initial_outputs()`` (outputs from parameters and inputs in
    initialization mode), ``step(t, h)``, and ``get_memory()`` /
    ``set_memory(m)`` for state beyond the variables.
    """

    VARIABLES: tuple = ()
    # JSON file in the FMU's resources with every parameter's start value (written by the build).
    DEFAULTS_FILE = ""
    MODEL_DESCRIPTION = ""
    AUTHOR = "quadrotor-fmu"

    log_categories = {
        "logStatusWarning": "Messages with fmi2Warning status",
        "logStatusDiscard": "Messages with fmi2Discard status",
        "logStatusError": "Messages with fmi2Error status: a failed call, naming the variable and value",
        "logAll": "All messages",
    }

    def __init__(self, **kwargs):
        if self.DEFAULTS_FILE:
            self.VARIABLES = self._with_defaults(kwargs.get("resources"))
        super().__init__(**kwargs)
        self.start_time = 0.0
        self.author = self.AUTHOR
        self.description = self.MODEL_DESCRIPTION
        self.values: list = []
        self.vr: dict[str, int] = {}
        self._settable: set[int] = set()
        self._fixed: set[int] = set()
        self._real_vrs: set[int] = set()
        self.failure: str | None = None
        self.initializing = False
        self._last_get_vrs = self._last_get_slice = None
        self._initial_warning = None
        self._last_set_vrs = self._last_set_slice = None
        for var in self.VARIABLES:
            self._declare(var)

    # ------------------------------------------------------------------ variables
    def _with_defaults(self, resources) -> tuple:
        """VARIABLES with every parameter's start value taken from DEFAULTS_FILE."""
        with (Path(resources or ".") / self.DEFAULTS_FILE).open() as f:
            defaults = json.load(f)
        variables = []
        for var in self.VARIABLES:
            if var.causality == "parameter":
                if var.name not in defaults:
                    raise KeyError(f"{self.DEFAULTS_FILE} has no default for parameter {var.name}")
                var = var._replace(start=defaults[var.name])
            variables.append(var)
        return tuple(variables)

    def _declare(self, var: Var) -> None:
        vr = len(self.vars)  # pythonfmu numbers value references in registration order
        self.values.append(var.start)
        store = self.values
        variability = var.variability or ("fixed" if var.causality == "parameter" else
                                          "continuous" if var.kind == "Real" else "discrete")
        settable = var.causality in ("input", "parameter")

        def getter(i=vr):
            return store[i]

        def setter(x, i=vr):
            store[i] = x

        self.register_variable(
            _KINDS[var.kind](var.name, causality=_CAUSALITY[var.causality],
                             variability=_VARIABILITY[variability], description=var.description,
                             getter=getter, setter=setter if settable else None),
            nested=False,
        )
        self.vr[var.name] = vr
        if settable:
            self._settable.add(vr)
            if variability == "fixed":
                self._fixed.add(vr)
        if var.kind == "Real":
            self._real_vrs.add(vr)

    def vrs(self, *names: str) -> list[int]:
        return [self.vr[n] for n in names]

    def name_of(self, vr: int) -> str:
        return self.VARIABLES[vr].name

    # ------------------------------------------------------------------ failures
    def fail(self, message: str) -> None:
        """Log an error and refuse every later step until reset."""
        if self.failure is None:
            self.failure = message
        self.log(message, Fmi2Status.error, "logStatusError")

    def warn(self, message: str) -> None:
        self.log(message, Fmi2Status.warning, "logStatusWarning")

    def log(self, msg, status=Fmi2Status.ok, category=None, debug=None):
        # Hosts treat the message as a printf format string: escape '%'.
        super().log(str(msg).replace("%", "%%"), status, category)

    # ------------------------------------------------------------------ accessors
    def get_real(self, vrs):
        if self.initializing:
            self._refresh_initial_outputs()
        if vrs == self._last_get_vrs:  # hosts read the same block every step: one slice
            return self.values[self._last_get_slice]
        v = self.values
        self._remember_block(vrs, "get")
        return [v[i] for i in vrs]

    def get_integer(self, vrs):
        if self.initializing:
            self._refresh_initial_outputs()
        v = self.values
        return [v[i] for i in vrs]

    def _remember_block(self, vrs, which):
        """Cache a contiguous block of value references as a slice (None when it is not one)."""
        vrs = list(vrs)
        block = vrs and vrs == list(range(vrs[0], vrs[0] + len(vrs)))
        if which == "get":
            self._last_get_vrs = vrs if block else None
            self._last_get_slice = slice(vrs[0], vrs[0] + len(vrs)) if block else None
        elif block and self._settable.issuperset(vrs):
            self._last_set_vrs = vrs
            self._last_set_slice = slice(vrs[0], vrs[0] + len(vrs))

    def get_string(self, vrs):
        v = self.values
        return [v[i] for i in vrs]

    get_boolean = get_string

    def set_real(self, vrs, values):
        if vrs == self._last_set_vrs and math.isfinite(sum(values)):
            # The block a host sets every step: known settable, all finite, one slice assignment.
            self.values[self._last_set_slice] = values
            return
        v = self.values
        settable = self._settable
        try:
            self._remember_block(vrs, "set")
            for i, x in zip(vrs, values):
                if i not in settable:
                    self.fail(f"{self.name_of(i)} cannot be set now (it is not an input or a tunable parameter)")
                    continue
                if not math.isfinite(x):
                    self.fail(f"{self.name_of(i)} = {x!r} is not finite")
                    continue  # the previous value stays: nothing non-finite enters the state
                v[i] = float(x)
        except BaseException as error:  # noqa: BLE001 - nothing may reach pythonfmu
            self.fail(f"fmi2SetReal failed: {error!r}")

    def set_integer(self, vrs, values):
        self._set_other(vrs, values, int)

    def set_string(self, vrs, values):
        self._set_other(vrs, values, str)

    def set_boolean(self, vrs, values):
        self._set_other(vrs, values, bool)

    def _set_other(self, vrs, values, cast):
        try:
            for i, x in zip(vrs, values):
                if i not in self._settable or i in self._real_vrs:
                    self.fail(f"{self.name_of(i)} cannot be set to {x!r} now")
                    continue
                self.values[i] = cast(x)
        except BaseException as error:  # noqa: BLE001
            self.fail(f"setting values failed: {error!r}")

    # ------------------------------------------------------------------ lifecycle
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.start_time = start_time

    def enter_initialization_mode(self):
        self.initializing = True

    def _refresh_initial_outputs(self):
        if self.failure is not None:
            return
        try:
            self.configure()
            self.initial_outputs()
        except BaseException as error:  # noqa: BLE001 - refused for good at exit_initialization_mode
            message = f"initial outputs not available yet: {error}"
            if message != self._initial_warning:  # once per distinct problem, not at every read
                self._initial_warning = message
                self.warn(message)

    def exit_initialization_mode(self):
        self.initializing = False
        self._settable -= self._fixed
        self._last_set_vrs = self._last_set_slice = None
        if self.failure is not None:
            return
        try:
            self.configure()
            self.initial_outputs()
        except BaseException as error:  # noqa: BLE001
            self.fail(f"exitInitializationMode: {error}")

    def do_step(self, current_time, step_size):
        if self.failure is not None:
            self.log(f"doStep at t = {current_time!r} refused: {self.failure}", Fmi2Status.discard,
                     "logStatusDiscard")
            return False
        try:
            self.step(current_time, step_size)
            return True
        except BaseException as error:  # noqa: BLE001
            self.fail(f"doStep at t = {current_time!r}: {error}")
            return False

    def terminate(self):
        pass

    # ------------------------------------------------------------------ state
    def _get_fmu_state(self):
        # An immutable snapshot: the value store, the subclass's memory (tuples of plain values).
        return (tuple(self.values), self.get_memory(), frozenset(self._settable), self.failure, self.initializing)

    def _set_fmu_state(self, state):
        values, memory, settable, failure, initializing = state
        self.values[:] = values  # in place: the getters hold this list
        self._settable = set(settable)
        self._last_set_vrs = self._last_set_slice = None
        self.failure = failure
        self.initializing = initializing
        # The math objects follow the restored parameters (the state may come from another instance),
        # then take the restored memory.
        try:
            if failure is None:
                self.configure()
            self.set_memory(memory)
        except BaseException as error:  # noqa: BLE001 - nothing may reach pythonfmu
            self.fail(f"restoring the FMU state: {error}")

    # Serialized as JSON with tuples and sets tagged, not pickled: a state read back from a file
    # must not be able to run code in the host. JSON keeps every float exactly (repr), inf included.
    @staticmethod
    def _fmu_state_to_bytes(state) -> bytes:
        return json.dumps(_tagged(state), separators=(",", ":")).encode()

    @staticmethod
    def _fmu_state_from_bytes(data: bytes):
        return _untagged(json.loads(bytes(data).decode()))

    # ------------------------------------------------------------------ subclass hooks
    def configure(self) -> None:
        """Build the math objects from the current parameter values; raise on a bad parameter."""

    def initial_outputs(self) -> None:
        """Set the outputs from the parameters and inputs (initialization mode)."""

    def step(self, t: float, h: float) -> None:
        raise NotImplementedError

    def get_memory(self):
        return None

    def set_memory(self, memory) -> None:
        pass

    # ------------------------------------------------------------------ build-time metadata
    @classmethod
    def units_and_descriptions(cls) -> dict:
        return {v.name: (v.unit, v.description) for v in cls.VARIABLES}
