"""Reading the NPZ archives pathtrack writes (plans' profiles, rollouts), with clear errors.

Every saved object is an NPZ archive with a format name and a format version
beside its arrays; :func:`read_archive` checks all three and names the file
and the problem (not an NPZ archive, a single array, another program's
archive, a newer version, missing fields) instead of numpy's or zipfile's
traceback.
"""

from __future__ import annotations

import io
import os
import zipfile

import numpy as np


def read_archive(
    path: str | os.PathLike[str],
    *,
    kind: str,
    writer: str,
    format_key: str,
    format_value: str,
    version_key: str,
    version: int,
    required: tuple[str, ...],
    error: type[Exception],
) -> dict[str, np.ndarray]:
    """Return the arrays of a pathtrack NPZ archive, checked.

    Args:
        path: The file.
        kind: What it should hold, for the messages (``"PathProfile"``).
        writer: The method that writes it (``"PathProfile.save"``).
        format_key, format_value: The entry naming the format, and its value.
        version_key, version: The entry holding the format version, and the one read.
        required: Entries that must be present.
        error: The exception raised for a wrong or damaged file.

    Raises:
        FileNotFoundError: If there is no such file.
        error: If the file is not such an archive, has another version or lacks entries.
    """
    with open(path, "rb") as stream:
        raw = stream.read()
    where = repr(os.fspath(path))
    errors = (ValueError, OSError, zipfile.BadZipFile, EOFError)
    if not raw.startswith((b"PK\x03\x04", b"PK\x05\x06", b"\x93NUMPY")):
        raise error(f"{where} is not a {kind} file: it is not an NPZ archive ({_looks_like(raw)}); "
                    f"{kind} files are written by {writer}")
    try:
        loaded = np.load(io.BytesIO(raw), allow_pickle=False)
    except errors as exc:
        raise error(
            f"{where} is not a {kind} file (expected an NPZ archive written by {writer}): "
            f"{exc}"
        ) from exc
    if not isinstance(loaded, np.lib.npyio.NpzFile):
        raise error(
            f"{where} holds a single NumPy array, not a {kind} file (an NPZ archive "
            f"written by {writer})"
        )
    try:
        with loaded as npz:
            contents = {key: npz[key] for key in npz.files}
    except errors as exc:
        raise error(f"{where} is a damaged NPZ archive: {exc}") from exc
    found_format = str(contents.get(format_key, contents.get("format", "")))
    if found_format != format_value and found_format in _KNOWN:
        raise error(f"{where} is {_KNOWN[found_format]}, not a {kind} file ({kind} files are "
                    f"written by {writer})")
    if str(contents.get(format_key, "")) != format_value:
        raise error(
            f"{where} is an NPZ archive but not a {kind} file (no {format_key} = "
            f"{format_value!r} entry; its keys: {sorted(contents)})"
        )
    # files written before the version key was one name ("version") still load
    found = int(contents.get(version_key, contents.get("version", -1)))
    if found != version:
        raise error(f"{where} is {kind} format version {found}; this pathtrack reads "
                    f"version {version}")
    missing = [key for key in required if key not in contents]
    if missing:
        raise error(f"{where}: {kind} file lacks the fields {missing}")
    return contents


#: The formats pathtrack writes, and what they hold (for the message of a file given
#: where another is expected).
_KNOWN = {
    "pathtrack.PathProfile": "a plan's profile (saved by `pathtrack plan --save` or "
                             "PathProfile.save)",
    "pathtrack.rollout": "a closed-loop run (saved by --save-runs or Rollout.save)",
}


def _looks_like(raw: bytes) -> str:
    """What a file that is not an NPZ archive looks like, for the message."""
    head = raw[:64].lstrip()
    if not raw:
        return "it is empty"
    if head[:1] in (b"{", b"["):
        return "it looks like JSON, e.g. from --json"
    if head.startswith(b"<"):
        return "it looks like HTML or XML"
    try:
        head.decode("utf-8")
    except UnicodeDecodeError:
        return "its first bytes are not an NPZ's"
    return "it is text"
