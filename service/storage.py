"""Where the service's files live, and the one place that checks names and ids that reach the file system.

Every route that serves or stores a file by a name from a request goes through :func:`confined` (a relative
name inside a folder) or :func:`check_id` (the id of a job, model or recording). A name that leaves its folder
by ``..``, an absolute path, a NUL or a symbolic link pointing out is refused the same way everywhere.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any

from service.exceptions import InputNotFound, InsufficientStorage, InvalidInput, InvalidSpec, NotFound

__all__ = [
    "ID_PATTERN",
    "check_id",
    "confined",
    "confined_file",
    "list_files",
    "free_bytes",
    "require_free_space",
    "remove_tree",
    "read_spec_file",
]

#: Ids of jobs, models and recordings: a letter or digit, then letters, digits, ``_ . -`` (no ``..``).
ID_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.\-]{0,200}$")
#: Temporary, lock and hidden files are never listed or served.
_HIDDEN_SUFFIXES = (".partial", ".tmp", ".lock")


def check_id(value: object, kind: str, *, max_length: int = 201) -> str:
    """``value`` if it is a well-formed id of a ``kind`` (job, model, recording); else NotFound naming it.

    A malformed id is answered like an absent one (404): it cannot name anything the service holds.
    """
    if not isinstance(value, str) or len(value) > max_length or not ID_PATTERN.match(value) or ".." in value:
        raise NotFound(f"no {kind} {value!r}")
    return value


def confined(root: str | os.PathLike, name: str, *, folder: str = "the job folder") -> Path:
    """``root / name`` resolved, refusing names that leave ``root`` (``..``, absolute, NUL, symlinks out).

    Raises InvalidInput naming the file and ``folder`` (how the user knows ``root``).
    """
    if not isinstance(name, str) or not name or "\x00" in name or name.startswith(("/", "\\")):
        raise InvalidInput(f"file name {name!r} is not a relative path inside {folder}")
    parts = Path(name).parts
    if any(p in ("..", "") for p in parts) or "\\" in name:
        raise InvalidInput(f"file name {name!r} leaves {folder}")
    base = Path(root).resolve()
    path = (base / name).resolve()
    if not path.is_relative_to(base):
        raise InvalidInput(f"file name {name!r} leaves {folder}")
    return path


def confined_file(root: str | os.PathLike, name: str) -> Path | None:
    """The regular file ``root / name`` if it exists and stays inside ``root`` once links are followed.

    Returns None when there is no such file; a link that leads out of ``root`` counts as no file (NotFound
    is the caller's answer), so a stored link cannot expose a file outside the data directory.
    """
    base = Path(root).resolve()
    path = (base / name).resolve()
    if not path.is_relative_to(base):
        return None
    return path if path.is_file() else None


def list_files(root: str | os.PathLike) -> list[dict[str, Any]]:
    """Finished files under a folder: relative name and size; temporary, lock and hidden files left out."""
    base = Path(root)
    if not base.is_dir():
        return []
    out = []
    for p in sorted(base.rglob("*")):
        if p.is_file() and not p.name.endswith(_HIDDEN_SUFFIXES) and not p.name.startswith("."):
            out.append({"name": p.relative_to(base).as_posix(), "bytes": p.stat().st_size})
    return out


def free_bytes(path: str | os.PathLike) -> int:
    """Bytes available to this process on the volume holding ``path`` (its nearest existing parent)."""
    p = Path(path)
    while not p.exists() and p != p.parent:
        p = p.parent
    st = os.statvfs(p)
    return st.f_bavail * st.f_frsize


def require_free_space(path: str | os.PathLike, min_free_bytes: int | None, needed_bytes: int = 0) -> int:
    """The free bytes at ``path``; InsufficientStorage if fewer than ``min_free_bytes`` would be left after
    writing ``needed_bytes`` (the message names GEARCM_MIN_FREE_BYTES, its value and the free bytes)."""
    free = free_bytes(path)
    if min_free_bytes is None:
        return free
    if free - int(needed_bytes) < int(min_free_bytes):
        after = f", and the job would write about {int(needed_bytes)} bytes" if needed_bytes else ""
        raise InsufficientStorage(
            f"the data volume has {free} bytes free{after}; the service keeps at least {int(min_free_bytes)} "
            "bytes free (GEARCM_MIN_FREE_BYTES)"
        )
    return free


def remove_tree(path: str | os.PathLike) -> None:
    """Delete a folder so that it is never seen half-deleted: renamed to a hidden sibling, then removed."""
    import secrets
    import shutil

    p = Path(path)
    trash = p.with_name(f".deleting-{p.name}-{secrets.token_hex(3)}")
    os.replace(p, trash)
    shutil.rmtree(trash, ignore_errors=True)


def read_spec_file(path: str | os.PathLike) -> Any:
    """The parsed content of a ``.json`` or ``.toml`` spec file (any other suffix is read as TOML).

    Raises
    ------
    InputNotFound
        No such file.
    InvalidSpec
        The file cannot be parsed (field ``(file)``, with the parser's message and the file name).
    """
    p = Path(path)
    if not p.is_file():
        raise InputNotFound(f"{p}: no such spec file")
    text = p.read_text(encoding="utf-8")
    try:
        if p.suffix.lower() == ".json":
            import json

            return json.loads(text)
        import tomllib

        return tomllib.loads(text)
    except (ValueError, UnicodeDecodeError) as exc:  # JSONDecodeError and TOMLDecodeError are ValueErrors
        raise InvalidSpec("(file)", f"{p.name} cannot be parsed: {exc}") from None
