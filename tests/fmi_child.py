"""A child process (tests/fmu/fuzz_host.py) that runs FMI call programs on one FMU: a crash or a hang in it
fails the case that caused it and names it, and the child is started again for the next one."""

import json
import select
import subprocess
import sys
from pathlib import Path

HOST = Path(__file__).resolve().parent / "fmu" / "fuzz_host.py"
TIMEOUT = 60.0  # s for one program: a hang is a failure
FATAL = 4


class Child:
    """The fuzz host process for one FMU, restarted after a crash."""

    def __init__(self, fmu: Path):
        self.fmu = fmu
        self.process = None

    def start(self):
        self.process = subprocess.Popen([sys.executable, str(HOST), str(self.fmu)], stdin=subprocess.PIPE,
                                        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        ready = json.loads(self._line())
        self.variables = ready["ready"]

    def _line(self) -> str:
        readable, _, _ = select.select([self.process.stdout], [], [], TIMEOUT)
        if not readable:
            self.process.kill()
            raise AssertionError("the FMU hung: no answer within the time limit")
        line = self.process.stdout.readline()
        if not line:
            code = self.process.wait(timeout=10)
            error = self.process.stderr.read()[-3000:]
            self.process = None
            raise AssertionError(f"the host process died (exit {code}): {error}")
        return line

    def run(self, program: list) -> dict:
        if self.process is None:
            self.start()
        self.process.stdin.write(json.dumps(program) + "\n")
        self.process.stdin.flush()
        try:
            return json.loads(self._line())
        except AssertionError:
            self.process = None
            raise

    def close(self):
        if self.process is not None:
            self.process.stdin.close()
            self.process.wait(timeout=30)
