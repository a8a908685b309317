"""Zip archives (FMUs, SSPs) opened with bounded work: sizes and compression ratios checked, members streamed.

A damaged or hostile archive must end in a one-line error, not fill the disk
or the memory: every member is checked against a size limit and a
compression-ratio limit before it is read, and the bytes actually inflated
are counted while they are written, whatever the header claims.
"""

from __future__ import annotations

import os
import posixpath
import shutil
import zipfile
from pathlib import Path

from ..errors import QuadfmuError

__all__ = ["ArchiveError", "MAX_MEMBER_BYTES", "MAX_RATIO", "MAX_TOTAL_BYTES", "check_members", "extract_members",
           "read_member"]

MAX_MEMBER_BYTES = 1 << 30  # 1 GiB: no member of an FMU or SSP of this project comes near (a few MB)
MAX_TOTAL_BYTES = 2 << 30  # 2 GiB over the members extracted from one archive
MAX_RATIO = 200  # uncompressed / compressed: text compresses 5-20 times, binaries 2-4; bombs a thousand times
MAX_MEMBERS = 10_000
_CHUNK = 1 << 20


class ArchiveError(QuadfmuError):
    """An archive whose members are too large, too compressed, too many or unreadable."""


def _check(archive: zipfile.ZipFile, info: zipfile.ZipInfo, where: str, limit: int) -> None:
    if info.file_size > limit:
        raise ArchiveError(f"{where}!{info.filename}: {info.file_size} bytes uncompressed, more than {limit}")
    if info.compress_size and info.file_size / info.compress_size > MAX_RATIO:
        raise ArchiveError(f"{where}!{info.filename}: compressed {info.file_size / info.compress_size:.0f} to 1, "
                           f"more than {MAX_RATIO} to 1 (a zip bomb?)")


def check_members(archive: zipfile.ZipFile, names, where: str, limit: int = MAX_MEMBER_BYTES) -> list:
    """The ZipInfo of each of ``names``; ArchiveError if one is missing, too large or too compressed."""
    infos = []
    total = 0
    for name in names:
        try:
            info = archive.getinfo(name)
        except KeyError:
            raise ArchiveError(f"{where} has no member {name}") from None
        _check(archive, info, where, limit)
        total += info.file_size
        if total > MAX_TOTAL_BYTES:
            raise ArchiveError(f"{where}: the members to extract hold more than {MAX_TOTAL_BYTES} bytes")
        infos.append(info)
    return infos


def _copy(source, target, limit: int, label: str) -> int:
    written = 0
    while True:
        chunk = source.read(_CHUNK)
        if not chunk:
            return written
        written += len(chunk)
        if written > limit:
            raise ArchiveError(f"{label}: inflates to more than {limit} bytes (its header says less)")
        target.write(chunk)


def read_member(archive: zipfile.ZipFile, name: str, where: str, limit: int) -> bytes:
    """One member's bytes, at most ``limit`` of them."""
    info, = check_members(archive, [name], where, limit)
    try:
        with archive.open(info) as source:
            data = source.read(limit + 1)
    except (zipfile.BadZipFile, zipfile.LargeZipFile, OSError, EOFError, NotImplementedError) as error:
        raise ArchiveError(f"{where}!{name} cannot be read: {' '.join(str(error).split())}") from None
    if len(data) > limit:
        raise ArchiveError(f"{where}!{name}: inflates to more than {limit} bytes (its header says less)")
    return data


def extract_members(archive: zipfile.ZipFile, names, into, where: str) -> None:
    """Extract only ``names`` under ``into``, each streamed and counted; paths are kept inside ``into``."""
    into = Path(into)
    root = os.path.realpath(into)
    if len(archive.infolist()) > MAX_MEMBERS:
        raise ArchiveError(f"{where}: {len(archive.infolist())} members, more than {MAX_MEMBERS}")
    for info in check_members(archive, names, where):
        relative = posixpath.normpath(info.filename)
        target = os.path.realpath(into / relative)
        if relative.startswith(("../", "/")) or not target.startswith(root + os.sep):
            raise ArchiveError(f"{where}!{info.filename}: a path outside the archive")
        Path(target).parent.mkdir(parents=True, exist_ok=True)
        try:
            with archive.open(info) as source, open(target, "wb") as out:
                _copy(source, out, min(MAX_MEMBER_BYTES, info.file_size), f"{where}!{info.filename}")
        except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, NotImplementedError) as error:
            raise ArchiveError(f"{where}!{info.filename} cannot be extracted: {' '.join(str(error).split())}") from None


def extract_all(path, into, where: str | None = None) -> None:
    """Every member of the archive at ``path`` (an FMU), each checked, streamed and counted."""
    where = where or str(path)
    try:
        with zipfile.ZipFile(path) as archive:
            names = [i.filename for i in archive.infolist() if not i.is_dir()]
            extract_members(archive, names, into, where)
    except ArchiveError:
        shutil.rmtree(into, ignore_errors=True)
        raise
    except (zipfile.BadZipFile, OSError) as error:
        shutil.rmtree(into, ignore_errors=True)
        raise ArchiveError(f"{where} cannot be extracted: {' '.join(str(error).split())}") from None
