"""Atomic file output: write to a temporary name in the same folder, then rename.

A crash or a user error never leaves a half-written file behind, and a command that fails
before its first write leaves its output folder untouched.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from asvsim.errors import OutputError


def _default_file_mode() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


_FILE_MODE = _default_file_mode()


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` when the block succeeds.

    The parent folder is created on demand. On an exception the temporary file is removed.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        os.chmod(tmp_path, _FILE_MODE)  # mkstemp makes 0600; outputs are ordinary files
        os.replace(tmp_path, path)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "w", **kwargs: Any) -> Iterator[IO]:
    """Open a temporary file beside ``path`` for writing; rename it onto ``path`` on success."""
    with atomic_path(path) as tmp, open(tmp, mode, **kwargs) as f:
        yield f


def write_json(path: str | os.PathLike, data: Any) -> None:
    """Write ``data`` as indented JSON atomically (numpy scalars and arrays converted)."""
    with atomic_open(path, "w") as f:
        json.dump(to_jsonable(data), f, indent=2, sort_keys=False)
        f.write("\n")


def to_jsonable(obj: Any) -> Any:
    """Convert numpy scalars/arrays, tuples and paths recursively into JSON-safe values."""
    import numpy as np

    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, float) and not np.isfinite(obj):
        return None
    if isinstance(obj, os.PathLike):
        return str(obj)
    return obj


def write_netcdf(ds: Any, path: str | os.PathLike) -> None:
    """Write an xarray Dataset as netCDF3 (64-bit offsets, xarray's scipy engine) atomically."""
    with atomic_path(path) as tmp:
        ds.to_netcdf(tmp, engine="scipy", format="NETCDF3_64BIT")


# -- whole output folders -----------------------------------------------------------------------

#: The file every output folder of an asvsim command holds: what was written (sha256 and size of
#: each file), by which command line and asvsim version. Its presence marks a folder that a
#: command may replace as a whole without ``--force``.
MANIFEST_NAME = "manifest.json"


def _dir_mode() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return 0o777 & ~umask


def _output_error(message: str) -> OutputError:
    return OutputError(message)


def is_asvsim_folder(path: str | os.PathLike, markers: tuple[str, ...] = ()) -> bool:
    """Whether ``path`` holds asvsim's manifest.json (or one of ``markers``) at its top."""
    p = Path(path)
    return any((p / m).is_file() for m in (MANIFEST_NAME, *markers))


def check_output_folder(
    target: str | os.PathLike,
    force: bool = False,
    inputs: tuple = (),
    markers: tuple[str, ...] = (),
    option: str = "--out",
) -> Path:
    """Refuse an output folder that cannot be (re)written, before any work is done.

    The rules: ``target`` must not be an existing file nor lie under one; the nearest existing
    folder above it must be writable; an existing non-empty folder is replaced (as a whole) only
    when it holds asvsim's manifest.json (or one of ``markers``) or with ``force``; it must not
    hold an input (which the replacement would delete), nor be the current folder or above it.

    Returns
    -------
    pathlib.Path
        ``target`` as an absolute path.

    Raises
    ------
    OutputError
        One line naming the option, the path and what is wrong.
    """
    raw = str(target)
    if not raw.strip():
        raise _output_error(f"{option}: empty path")
    t = Path(os.path.abspath(target))
    if t.parent == t:
        raise _output_error(f"{option} {raw}: is the root folder; choose a new folder")
    # the first existing ancestor decides: a file means "under a file"
    ancestor = t
    while not ancestor.exists() and not ancestor.is_symlink():
        ancestor = ancestor.parent
    if ancestor != t and not ancestor.is_dir():
        raise _output_error(f"{option} {raw}: {ancestor} is a file, not a folder")
    if ancestor == t:
        if not t.is_dir():
            raise _output_error(f"{option} {raw}: exists and is a file, not a folder")
        ancestor = t.parent
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise _output_error(f"{option} {raw}: cannot write in {ancestor} (permission denied)")
    if t.is_dir():
        cwd = Path(os.getcwd())
        if t == cwd or t in cwd.parents:
            raise _output_error(f"{option} {raw}: is the current folder or holds it; choose a new folder")
        for item in inputs:
            p = Path(os.path.abspath(item))
            if p == t or t in p.parents:
                raise _output_error(
                    f"{option} {raw}: holds the input {item}, which replacing the folder would delete; "
                    "choose another output folder"
                )
        if not force and any(t.iterdir()) and not is_asvsim_folder(t, markers):
            raise _output_error(
                f"{option} {raw}: folder exists, is not empty and was not written by asvsim (no "
                f"{MANIFEST_NAME}); use --force to replace it, or another {option}"
            )
    return t


def file_sha256(path: str | os.PathLike) -> str:
    """Hex sha256 of a file's bytes."""
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def write_manifest(
    folder: str | os.PathLike, command: list[str] | None = None, version: str | None = None
) -> Path:
    """Write ``folder/manifest.json``: every file under ``folder`` (its own manifest excluded)
    with sha256 and size in bytes, in path order, the command line and the asvsim version."""
    import datetime as _dt

    root = Path(folder)
    files = []
    for p in sorted(q for q in root.rglob("*") if q.is_file()):
        rel = p.relative_to(root).as_posix()
        if rel == MANIFEST_NAME:
            continue
        files.append({"path": rel, "sha256": file_sha256(p), "bytes": p.stat().st_size})
    data = {
        "asvsim": version,
        "command": list(command or []),
        "written_utc": _dt.datetime.now(_dt.UTC).replace(microsecond=0).isoformat(),
        "files": files,
    }
    write_json(root / MANIFEST_NAME, data)
    return root / MANIFEST_NAME


def _made_dirs(path: Path) -> list[Path]:
    """Create ``path`` and its missing parents; return those created, deepest first."""
    made = []
    p = path
    while not p.exists():
        made.append(p)
        p = p.parent
    path.mkdir(parents=True, exist_ok=True)
    return made


#: File inside a temporary output folder naming the process writing it ("host pid"), so a
#: later run can tell a folder left by a killed process (SIGKILL, power loss) from one that a
#: live process is still writing; removed before the folder is renamed into place.
WRITER_NAME = ".asvsim-writer"


def _writer_id() -> str:
    import socket

    return f"{socket.gethostname()} {os.getpid()}"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    return True


def remove_stale_temporaries(target: str | os.PathLike) -> list[Path]:
    """Remove the temporary folders of ``target`` (``.NAME.*.partial`` beside it) that a
    process on this host made and that died before finishing (SIGKILL, power loss: nothing
    could clean them then). Folders of live processes, of other hosts, or without the writer
    file are left alone. Returns the folders removed."""
    import shutil
    import socket

    t = Path(target)
    removed = []
    if not t.parent.is_dir():
        return removed
    host = socket.gethostname()
    for p in t.parent.glob(f".{t.name}.*.partial"):
        try:
            who, pid = (p / WRITER_NAME).read_text().rsplit(" ", 1)
            stale = who == host and not _alive(int(pid))
        except (OSError, ValueError):
            continue
        if stale:
            shutil.rmtree(p, ignore_errors=True)
            removed.append(p)
    return removed


@contextlib.contextmanager
def output_folder(
    target: str | os.PathLike,
    force: bool = False,
    command: list[str] | None = None,
    version: str | None = None,
    inputs: tuple = (),
    markers: tuple[str, ...] = (),
    seed_files: tuple[str, ...] = (),
) -> Iterator[Path]:
    """Yield a new temporary folder beside ``target``; when the block completes, write its
    manifest.json and rename it onto ``target`` (an existing target is moved aside first, then
    deleted), so ``target`` is always either the old folder or the complete new one.

    The rules of :func:`check_output_folder` are applied first. On any exception (a user error,
    a KeyboardInterrupt) the temporary folder and any parent folder created for it are removed,
    and the old ``target``, if any, is left as it was. ``seed_files`` (names relative to the
    folder) are copied from an existing ``target`` into the temporary folder first (a resumed
    sweep reads its earlier rows from there).
    """
    import shutil

    t = check_output_folder(target, force, inputs, markers)
    made = _made_dirs(t.parent)
    remove_stale_temporaries(t)
    tmp: Path | None = None
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f".{t.name}.", suffix=".partial", dir=t.parent))
        (tmp / WRITER_NAME).write_text(_writer_id())
        for name in seed_files:
            src = t / name
            if src.is_file():
                (tmp / name).parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(src, tmp / name)
        yield tmp
        (tmp / WRITER_NAME).unlink()
        write_manifest(tmp, command, version)
        os.chmod(tmp, _dir_mode())  # mkdtemp makes 0700; outputs are ordinary folders
        _swap_into_place(tmp, t)
        tmp = None
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
            for d in made:  # deepest first; only the folders this call created, if still empty
                with contextlib.suppress(OSError):
                    d.rmdir()


def _swap_into_place(new: Path, target: Path) -> None:
    """Rename ``new`` onto ``target``; an existing ``target`` is renamed aside first and
    deleted after, and put back if the second rename fails or is interrupted."""
    import shutil

    if not target.exists() and not target.is_symlink():
        os.rename(new, target)
        return
    old = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".old", dir=target.parent))
    os.rmdir(old)
    os.rename(target, old)
    try:
        os.rename(new, target)
    except BaseException:
        if not target.exists():
            os.rename(old, target)
        raise
    shutil.rmtree(old, ignore_errors=True)


def check_output_file(target: str, force: bool = False, inputs: tuple = (), option: str = "--out") -> Path:
    """Refuse an output file that cannot be written, before any work.

    The rules: a non-empty path; not a folder; not under a file; the nearest existing folder
    above it writable; not one of ``inputs``; an existing file replaced only with ``force``.

    Raises
    ------
    OutputError
        One line naming the option, the path and what is wrong.
    """
    raw = str(target)
    if not raw.strip():
        raise OutputError(f"{option}: empty path")
    t = Path(os.path.abspath(target))
    if t.is_dir():
        raise OutputError(f"{option} {raw}: is a folder; give a file name")
    ancestor = t.parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise OutputError(f"{option} {raw}: {ancestor} is a file, not a folder")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise OutputError(f"{option} {raw}: cannot write in {ancestor} (permission denied)")
    for item in inputs:
        if Path(os.path.abspath(item)) == t:
            raise OutputError(f"{option} {raw}: is the input {item}; choose another file")
    if t.exists() and not force:
        raise OutputError(f"{option} {raw}: exists; use --force to replace it")
    return t
