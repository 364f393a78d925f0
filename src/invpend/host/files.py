"""Writing files so that a kill at any moment leaves the old file or the new one, never half of one; reading TOML
files with one-line errors."""

from __future__ import annotations

import os
import stat
import tempfile
import tomllib
from pathlib import Path

from invpend.errors import ConfigError, InvalidValue, UsageError, WriteError


def seed_folders(folder: Path) -> list[Path]:
    """The ``seed-N`` folders of a run of several seeds, ordered by N (``seed-2`` before ``seed-10``)."""
    found = [p for p in Path(folder).glob("seed-*") if p.is_dir() and p.name[len("seed-"):].isdigit()]
    return sorted(found, key=lambda p: int(p.name[len("seed-"):]))


def atomic_write(path: Path, write, durable: bool = True) -> None:
    """Call ``write(file)`` on a temporary file beside ``path``, fsync, then rename it over ``path``.

    :param durable: fsync the file and its folder, so that the new content survives a power cut; a file
        that is rebuilt from a durable one anyway (``progress.csv`` from the checkpoint) can skip the cost
    """
    path = Path(path)
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            if durable:
                os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes the file private; give it the usual permissions
        os.replace(tmp, path)
    except BaseException as e:
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)
        if isinstance(e, OSError):
            raise WriteError(f"cannot write {path}: {e.strerror or e}", e.errno) from None
        raise
    if not durable:
        return
    dir_fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)


def remove_leftovers(folder: Path) -> list[Path]:
    """Delete the temporary files that a kill in the middle of :func:`atomic_write` left in ``folder``; their
    targets hold the old content, which the kill did not touch. Returns the files deleted."""
    gone = [p for p in Path(folder).glob(".*.tmp") if p.is_file()]
    for p in gone:
        p.unlink()
    return gone


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


BOM = b"\xef\xbb\xbf"
"""The UTF-8 byte order mark some editors (Excel, Notepad) put at a text file's start."""


def not_a_regular_file(path: str | Path) -> str | None:
    """Why ``path`` cannot be read as a file's contents (a folder, a FIFO, a device: reading one would wait or read
    for ever), or None where it is a regular file or does not exist (the reader says so). Not a path at all (an
    integer would be opened as a file descriptor, the user's own) is a reason too."""
    if not isinstance(path, (str, os.PathLike)):
        return f"is not a path: give a str or a pathlib.Path, not a {type(path).__name__}"
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return None
    if stat.S_ISDIR(mode):
        return "is a folder"
    return None if stat.S_ISREG(mode) else "is not a regular file (a FIFO or a device?)"


def read_lines(path: str | Path, what: str) -> list[str]:
    """The lines of the text file at ``path`` (UTF-8, a byte order mark skipped); :class:`~invpend.errors.InvalidValue`
    naming ``what`` (``log``, ``signal``) in one line if it is missing, a folder, not a regular file or not text."""
    why = not_a_regular_file(path)
    if why:
        raise InvalidValue(f"{what} {path} {why}")
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:
            return f.read().splitlines()
    except FileNotFoundError:
        raise InvalidValue(f"{what} {path} does not exist") from None
    except IsADirectoryError:
        raise InvalidValue(f"{what} {path} is a folder") from None
    except UnicodeDecodeError as e:
        raise InvalidValue(f"{what} {path} is not a CSV text file: {e}") from None


def read_toml(path: str | Path, what: str = "config") -> dict:
    """The tables of a TOML file; :class:`~invpend.errors.ConfigError` (naming ``what`` file) if it is missing,
    not a regular file, unreadable or not TOML. A UTF-8 byte order mark is skipped."""
    why = not_a_regular_file(path)
    if why:
        raise ConfigError(f"{what} file {path} {why}")
    try:
        with open(path, "rb") as f:
            data = f.read()
        return tomllib.loads(data.removeprefix(BOM).decode())
    except FileNotFoundError:
        raise ConfigError(f"{what} file {path} does not exist") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise ConfigError(f"{what} file {path} is not valid TOML: {e}") from None
    except OSError as e:
        raise ConfigError(f"cannot read {what} file {path}: {e.strerror}") from None


def check_folder(path: str | Path, what: str) -> Path:
    """``path`` as a folder to write ``what`` into, refused in one line (:class:`~invpend.errors.UsageError`) before
    any work if it cannot be one, or become one: a file there or above it, or no right to write where it would be
    made."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise UsageError(f"cannot write {what} into {path}: it is a file")
    existing = next(q for q in [p, *p.parents] if q.exists())
    if not existing.is_dir():
        raise UsageError(f"cannot write {what} into {path}: {existing} is a file")
    if not os.access(existing, os.W_OK):
        raise UsageError(f"cannot write {what} into {path}: permission denied")
    return p


def check_apart(outputs: dict[str, str | Path | None], inputs: dict[str, str | Path | None] | None = None) -> None:
    """:class:`~invpend.errors.UsageError` before any work if an output (by what it is) would land on one of the
    command's inputs or on another of its outputs: the same file by any name (symbolic links, ``./``, ``..``)."""
    seen: dict[str, str] = {}
    for kind, named in (("input", inputs or {}), ("output", outputs)):
        for what, path in named.items():
            if path is None:
                continue
            key = os.path.realpath(path)
            if key in seen and (kind == "output"):
                raise UsageError(f"the {what} {path} is the same file as the {seen[key]}: it would be overwritten; "
                                 f"give another")
            seen.setdefault(key, what)
