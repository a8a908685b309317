"""FMU state blobs: tagged JSON with a format version and the FMU's identity, validated before any use.

A blob read back from a file must not be able to run code in the host (so:
JSON, never pickle), and no blob, however damaged or crafted, may change an
instance before it is known to be one of this FMU's states: shape, types,
lengths and the settable set are all checked first.
"""

from __future__ import annotations

import hashlib
import json
import math

__all__ = ["FORMAT", "MAX_STATE_BYTES", "VERSION", "FmuState", "InvalidState", "decode_state", "encode_state",
           "fingerprint", "owner_of"]

FORMAT = "quadfmu-fmu-state"
VERSION = 2
MAX_STATE_BYTES = 32 << 20  # a state is the value store (at most a few MB of strings) and some memory
PHASES = ("instantiated", "initialization", "stepping", "terminated")
_KEYS = {"format", "version", "fmu", "variables", "values", "memory", "settable", "bad", "failure", "phase"}
_TYPES = {"Real": (float,), "Integer": (int,), "Boolean": (bool,), "String": (str,)}


class InvalidState:
    """What deserializing a blob that is not a state of this FMU gives: restoring it is refused with ``reason``."""

    __slots__ = ("reason",)

    def __init__(self, reason: str):
        self.reason = reason


class FmuState:
    """A checked state of one FMU class (``owner``): what getFMUstate and a good deserialization give."""

    __slots__ = ("owner", "values", "memory", "settable", "bad", "failure", "phase")

    def __init__(self, owner: tuple, values: tuple, memory, settable: frozenset, bad: frozenset, failure, phase):
        self.owner = owner  # (class name, fingerprint of its variables)
        self.values, self.memory, self.settable, self.bad = values, memory, settable, bad
        self.failure, self.phase = failure, phase

    def as_json(self) -> dict:
        return {"format": FORMAT, "version": VERSION, "fmu": self.owner[0], "variables": self.owner[1],
                "values": list(self.values), "memory": self.memory, "settable": sorted(self.settable),
                "bad": sorted(self.bad), "failure": self.failure, "phase": self.phase}


def owner_of(slave_class) -> tuple:
    return (slave_class.__name__, fingerprint(slave_class.VARIABLES))


def fingerprint(variables) -> str:
    """The FMU's identity in a state: a digest of its variables' names, types and causalities."""
    text = "\n".join(f"{v.name}|{v.kind}|{v.causality}" for v in variables)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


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
        if set(obj) == {"tuple"} and isinstance(obj["tuple"], list):
            return tuple(_untagged(x) for x in obj["tuple"])
        if set(obj) == {"set"} and isinstance(obj["set"], list):
            return frozenset(_untagged(x) for x in obj["set"])
        raise ValueError("an object that is neither a tuple nor a set")
    if isinstance(obj, list):
        return [_untagged(x) for x in obj]
    return obj


def encode_state(state: FmuState) -> bytes:
    # JSON keeps every float exactly (repr); tuples and sets are tagged.
    return json.dumps({k: _tagged(v) for k, v in state.as_json().items()}, separators=(",", ":")).encode()


def decode_state(data, slave_class) -> FmuState | InvalidState:
    """The state of ``data`` if it is a state of ``slave_class``; an :class:`InvalidState` otherwise."""
    try:
        if not isinstance(data, (bytes, bytearray)):
            return InvalidState(f"the serialized state is a {type(data).__name__}, not bytes")
        if len(data) > MAX_STATE_BYTES:
            return InvalidState(f"the serialized state has {len(data)} bytes, more than {MAX_STATE_BYTES}")
        try:
            raw = json.loads(bytes(data).decode("utf-8"))
        except UnicodeDecodeError:
            return InvalidState("the serialized state is not UTF-8 text")
        except RecursionError:
            return InvalidState("the serialized state is nested too deeply")
        except ValueError as error:
            return InvalidState(f"the serialized state is not JSON: {error}")
        return check_state(raw, slave_class)
    except RecursionError:
        return InvalidState("the serialized state is nested too deeply")
    except (TypeError, ValueError, MemoryError) as error:
        return InvalidState(f"the serialized state cannot be read: {error}")


def check_state(raw, slave_class) -> FmuState | InvalidState:
    """``raw`` (decoded JSON) as a state of ``slave_class``, every field checked; InvalidState if any is wrong."""
    variables = slave_class.VARIABLES
    if not isinstance(raw, dict) or set(raw) != _KEYS:
        return InvalidState("not an FMU state of this format (its fields are not "
                            f"{', '.join(sorted(_KEYS))})")
    if raw["format"] != FORMAT or raw["version"] != VERSION:
        return InvalidState(f"state format {raw['format']!r} version {raw['version']!r}: this FMU reads "
                            f"{FORMAT!r} version {VERSION}")
    owner = owner_of(slave_class)
    if (raw["fmu"], raw["variables"]) != owner:
        return InvalidState(f"a state of {raw['fmu']!r} (variables {raw['variables']!r}), not of this "
                            f"{slave_class.__name__} (variables {fingerprint(variables)})")
    values = raw["values"]
    if not isinstance(values, list) or len(values) != len(variables):
        return InvalidState(f"the state holds {len(values) if isinstance(values, list) else 'no'} values, "
                            f"the FMU has {len(variables)} variables")
    for var, value in zip(variables, values):
        allowed = _TYPES[var.kind]
        if not isinstance(value, allowed) or (var.kind in ("Real", "Integer") and isinstance(value, bool)):
            if var.kind == "Real" and isinstance(value, int) and not isinstance(value, bool):
                continue  # JSON spells 2.0 as 2 only if written by hand; accept the number
            return InvalidState(f"{var.name} = {value!r} in the state is not a {var.kind}")
        if var.kind == "Real" and not math.isfinite(value):
            return InvalidState(f"{var.name} = {value!r} in the state is not finite")
        if var.kind == "String" and len(value) > slave_class.max_length(var):
            return InvalidState(f"{var.name} in the state has {len(value)} characters, more than "
                                f"{slave_class.max_length(var)}")
    settable = raw["settable"]
    allowed = slave_class.settable_references()
    if not isinstance(settable, list) or not all(isinstance(i, int) and not isinstance(i, bool) for i in settable) \
            or not set(settable) <= allowed:
        return InvalidState("the state's settable variables are not inputs or parameters of this FMU")
    bad = raw["bad"]
    if not isinstance(bad, list) or not all(isinstance(i, int) and not isinstance(i, bool) and 0 <= i < len(variables)
                                            for i in bad):
        return InvalidState("the state's refused values are not variables of this FMU")
    if raw["failure"] is not None and not isinstance(raw["failure"], str):
        return InvalidState("the state's failure is not a message")
    if raw["phase"] not in PHASES:
        return InvalidState(f"the state's phase {raw['phase']!r} is not one of {', '.join(PHASES)}")
    try:
        memory = slave_class.check_memory(_untagged(raw["memory"]))
    except (TypeError, ValueError, KeyError, IndexError) as error:
        return InvalidState(f"the state's model memory is not this FMU's: {error}")
    return FmuState(owner, tuple(float(v) if var.kind == "Real" else v for var, v in zip(variables, values)),
                    memory, frozenset(settable), frozenset(bad), raw["failure"], raw["phase"])
