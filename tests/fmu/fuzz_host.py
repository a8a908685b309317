"""A child process that runs FMI call programs on one FMU, raw, and reports what each call returned.

    python fuzz_host.py FMU_PATH

Reads one JSON program per line on stdin; for each, instantiates the FMU anew,
runs its calls through the raw fmi2* functions, frees the instance and writes
one JSON line: the status of every call and whether every Real output read
after a successful doStep was finite. The parent (test_fuzz.py) watches this
process: a crash or a hang shows as a dead or silent child, naming the
program that did it.
"""

from __future__ import annotations

import json
import math
import sys
from ctypes import byref, c_char, c_char_p, c_double, c_int, c_size_t, c_uint, c_void_p

from quadfmu.fmi import FmuInstance

FATAL = 4


def _array(ctype, values):
    return (ctype * len(values))(*values)


def run(path: str, program: list, n: int) -> dict:
    statuses, nonfinite = [], []
    inst = FmuInstance(path, "fuzz")
    fn, c = inst.raw, inst.component
    outputs = [v.valueReference for v in inst.model_description.modelVariables
               if v.causality == "output" and v.type == "Real"]
    states: list = []  # FMU states taken or deserialized (None once freed)
    blobs: list = []  # serialized states
    try:
        for call in program:
            name, args = call[0], call[1:]
            status = 0
            if name == "setup":
                status = fn("fmi2SetupExperiment")(c, 0, 0.0, args[0], 0, 0.0)
            elif name == "enter":
                status = fn("fmi2EnterInitializationMode")(c)
            elif name == "exit":
                status = fn("fmi2ExitInitializationMode")(c)
            elif name == "step":
                status = fn("fmi2DoStep")(c, args[0], args[1], 1)
                if status == 0:
                    values = (c_double * len(outputs))()
                    fn("fmi2GetReal")(c, _array(c_uint, outputs), len(outputs), values)
                    bad = [outputs[k] for k, x in enumerate(values) if not math.isfinite(x)]
                    if bad:
                        nonfinite.append({"call": len(statuses), "vrs": bad})
            elif name in ("getReal", "getInteger", "getBoolean", "getString"):
                vrs = [v % 2**32 for v in args[0]]
                ctype = {"getReal": c_double, "getInteger": c_int, "getBoolean": c_int, "getString": c_char_p}[name]
                out = (ctype * len(vrs))()
                status = fn(f"fmi2Get{name[3:]}")(c, _array(c_uint, vrs), len(vrs), out)
                if name == "getString":
                    [out[k] and out[k].decode("utf-8", "replace") for k in range(len(vrs))]  # read every pointer
            elif name in ("setReal", "setInteger", "setBoolean", "setString"):
                vrs, values = [v % 2**32 for v in args[0]], args[1]
                k = min(len(vrs), len(values))
                if name == "setReal":
                    array = _array(c_double, [float(x) for x in values[:k]])
                elif name == "setString":
                    array = _array(c_char_p, [str(x).encode("utf-8", "surrogatepass") for x in values[:k]])
                else:
                    array = _array(c_int, [max(-2**31, min(2**31 - 1, int(x))) for x in values[:k]])
                status = fn(f"fmi2Set{name[3:]}")(c, _array(c_uint, vrs[:k]), k, array)
            elif name == "getState":
                state = c_void_p()
                status = fn("fmi2GetFMUstate")(c, byref(state))
                states.append(state if status < FATAL else None)
            elif name == "setState":
                live = [s for s in states if s is not None]
                if live:
                    status = fn("fmi2SetFMUstate")(c, live[args[0] % len(live)])
            elif name == "freeState":
                live = [k for k, s in enumerate(states) if s is not None]
                if live:
                    k = live[args[0] % len(live)]
                    status = fn("fmi2FreeFMUstate")(c, byref(states[k]))
                    states[k] = None
            elif name == "serialize":
                live = [s for s in states if s is not None]
                if live:
                    state = live[args[0] % len(live)]
                    size = c_size_t()
                    status = fn("fmi2SerializedFMUstateSize")(c, state, byref(size))
                    if status < FATAL and size.value < 1 << 28:
                        data = (c_char * size.value)()
                        status = max(status, fn("fmi2SerializeFMUstate")(c, state, data, size.value))
                        blobs.append(bytes(data))
            elif name == "deserialize":
                kind, payload = args
                if kind == "blob" and blobs:
                    data = blobs[payload % len(blobs)]
                elif kind == "mutated" and blobs:
                    blob = bytearray(blobs[payload[0] % len(blobs)])
                    for position, byte in payload[1]:
                        if blob:
                            blob[position % len(blob)] = byte
                    data = bytes(blob[: max(0, len(blob) - payload[2])])
                else:
                    data = payload.encode("utf-8", "surrogatepass") if isinstance(payload, str) else b""
                state = c_void_p()
                buffer = (c_char * max(len(data), 1)).from_buffer_copy(data or b"\0")
                status = fn("fmi2DeSerializeFMUstate")(c, buffer, len(data), byref(state))
                states.append(state if status < FATAL else None)
            elif name == "reset":
                status = fn("fmi2Reset")(c)
            elif name == "terminate":
                status = fn("fmi2Terminate")(c)
            statuses.append(int(status))
            if status >= FATAL:
                break
    finally:
        for state in states:
            if state is not None:
                fn("fmi2FreeFMUstate")(c, byref(state))
        inst.free()
    return {"statuses": statuses, "nonfinite": nonfinite,
            "messages": [[m.status, m.message[:300]] for m in inst.messages[:200]]}


def main():
    path = sys.argv[1]
    n = len(FmuInstance(path, "probe").variables)
    print(json.dumps({"ready": n}), flush=True)
    for line in sys.stdin:
        program = json.loads(line)
        print(json.dumps(run(path, program, n)), flush=True)


if __name__ == "__main__":
    main()
