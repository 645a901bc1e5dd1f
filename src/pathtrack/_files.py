"""Writing output files safely: whole or not at all, and inside the folder asked for.

Every file pathtrack writes (JSON summaries, NPZ plans and rollouts, HTML pages) goes
to a uniquely named temporary file in the destination's folder, which is then renamed
over the destination (``os.replace``, atomic on one file system): a reader never sees a
half-written file, concurrent writers of the same name leave one complete file, and an
interrupt leaves the old file or the new one. File names built from user text (a run's
``case``) are sanitised and checked to stay inside their folder.
"""

from __future__ import annotations

import io
import os
import re
import tempfile
from pathlib import Path

from pathtrack.exceptions import ConfigError

_UNSAFE = re.compile(r"[^A-Za-z0-9._+-]+")


def safe_name(text: str, default: str = "run") -> str:
    """Return ``text`` as a plain file name: no folder, no leading dot, only
    ``[A-Za-z0-9._+-]`` (anything else becomes ``_``); ``default`` if nothing is left."""
    name = _UNSAFE.sub("_", str(text)).strip("._")
    return name or default


def inside(folder: str | os.PathLike[str], name: str) -> Path:
    """Return ``folder / name``, checked to lie inside ``folder``.

    Raises:
        ConfigError: If the name would leave the folder (it should have been sanitised).
    """
    base = Path(folder).resolve()
    path = (base / name).resolve()
    if path.parent != base:
        raise ConfigError(f"the output name {name!r} would leave the folder {folder}")
    return path


def write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` through a unique temporary file renamed over it.

    Raises:
        ConfigError: If the folder is missing or not a folder, ``path`` is a folder, or
            the write fails (permission, a full disk); the temporary file is removed.
    """
    path = Path(path)
    folder = path.parent
    if path.is_dir():
        raise ConfigError(f"cannot write {path}: it is a folder; give a file name")
    if not folder.is_dir():
        raise ConfigError(f"cannot write {path}: the folder {folder} does not exist"
                          + (" (it is a file)" if folder.exists() else ""))
    try:
        handle = tempfile.NamedTemporaryFile(dir=folder, prefix=f".{path.name}.",
                                             suffix=".tmp", delete=False)
    except OSError as exc:
        raise ConfigError(f"cannot write {path}: {exc.strerror or exc}") from exc
    tmp = Path(handle.name)
    try:
        with handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise ConfigError(f"cannot write {path}: {exc.strerror or exc}") from exc
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def write_text(path: str | os.PathLike[str], text: str) -> Path:
    """:func:`write_bytes` of UTF-8 text."""
    return write_bytes(path, text.encode("utf-8"))


def write_npz(path: str | os.PathLike[str], **arrays: object) -> Path:
    """:func:`write_bytes` of an uncompressed NPZ archive of ``arrays`` (no suffix added)."""
    import numpy as np

    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return write_bytes(path, buffer.getvalue())
