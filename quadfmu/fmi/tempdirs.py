"""Private temporary folders whose names carry the owning process, so that those of killed runs can be removed.

A run killed with SIGKILL cannot clean up; the next one of the same kind does:
a folder ``quadfmu_<kind>_<pid>_<random>`` whose process no longer exists is
removed when a new folder of that kind is made.
"""

from __future__ import annotations

import os
import re
import shutil
import tempfile
from pathlib import Path

__all__ = ["private_folder", "remove_stale"]

_NAME = re.compile(r"quadfmu_(?P<kind>[a-z]+)_(?P<pid>\d+)_")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def remove_stale(kind: str, folder=None) -> list[Path]:
    """Remove this user's ``quadfmu_<kind>_*`` folders in the temporary folder whose process is gone."""
    base = Path(folder or tempfile.gettempdir())
    removed = []
    try:
        entries = list(os.scandir(base))
    except OSError:
        return removed
    for entry in entries:
        match = _NAME.match(entry.name)
        if not match or match["kind"] != kind or int(match["pid"]) == os.getpid():
            continue
        try:
            if not entry.is_dir(follow_symlinks=False) or entry.stat(follow_symlinks=False).st_uid != os.getuid():
                continue
        except OSError:
            continue
        if not _alive(int(match["pid"])):
            shutil.rmtree(entry.path, ignore_errors=True)
            removed.append(Path(entry.path))
    return removed


def private_folder(kind: str) -> Path:
    """A new folder ``quadfmu_<kind>_<pid>_<random>`` in the temporary folder (stale ones removed first)."""
    remove_stale(kind)
    return Path(tempfile.mkdtemp(prefix=f"quadfmu_{kind}_{os.getpid()}_"))
