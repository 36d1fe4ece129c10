"""The checkpoint folder: its files, the manifest with their SHA-256, finding and checking them.

A checkpoint is a folder ``DIR/step_000000010000`` (:data:`PREFIX`) that holds ``model.zip``
(:data:`MODEL_FILE`), ``replay_buffer.pkl`` (:data:`BUFFER_FILE`), ``state.pkl``
(:data:`STATE_FILE`) and, written last, ``manifest.json`` (:data:`MANIFEST`: the step, each
file's size and SHA-256, the versions). :func:`verify_checkpoint` checks a folder against its
manifest; :func:`latest_checkpoint` skips a damaged one with a :class:`CheckpointWarning` and takes
the previous. One run per folder: a process holds its lock (``.lock``). What the files hold is
:mod:`sb3_continuing.runs.checkpoint_state`; writing them atomically and the callback are
:mod:`sb3_continuing.runs.checkpoint`.

Checkpoints hold pickles: load only checkpoints you trust.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import re
import warnings
from pathlib import Path
from typing import Any

import cloudpickle

__all__ = [
    "BUFFER_FILE",
    "FORMAT_VERSION",
    "MANIFEST",
    "MODEL_FILE",
    "PREFIX",
    "STATE_FILE",
    "CheckpointWarning",
    "CorruptCheckpointError",
    "checkpoint_step",
    "latest_checkpoint",
    "list_checkpoints",
    "verify_checkpoint",
]

#: Version of the checkpoint layout.
FORMAT_VERSION = 1
MANIFEST = "manifest.json"
MODEL_FILE = "model.zip"
BUFFER_FILE = "replay_buffer.pkl"
STATE_FILE = "state.pkl"
PREFIX = "step_"
_NAME = re.compile(rf"^{PREFIX}(\d+)$")
_FILES = (MODEL_FILE, BUFFER_FILE, STATE_FILE)


class CheckpointWarning(UserWarning):
    """A damaged checkpoint was skipped, or part of the state could not be saved."""


class CorruptCheckpointError(ValueError):
    """A checkpoint folder is damaged or partial (the message names the file)."""


# ------------------------------------------------------------------------------ files
def _fsync_path(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 22), b""):
            digest.update(block)
    return digest.hexdigest()


def _dump(path: Path, obj: Any) -> None:
    with path.open("wb") as f:
        cloudpickle.dump(obj, f, protocol=5)


def _load(path: Path) -> Any:
    with path.open("rb") as f:
        return cloudpickle.load(f)


def checkpoint_step(path: str | Path) -> int | None:
    """The step of a checkpoint folder's name (``step_000000001000`` -> 1000), else None."""
    match = _NAME.match(Path(path).name)
    return int(match.group(1)) if match else None


def list_checkpoints(directory: str | Path) -> list[Path]:
    """Checkpoint folders of ``directory`` (complete or not), oldest first.

    :param directory: a folder written by :func:`write_checkpoint`.
    """
    directory = Path(directory)
    if not directory.is_dir():
        return []
    found = [(checkpoint_step(p), p) for p in directory.iterdir() if p.is_dir()]
    return [p for step, p in sorted((s, p) for s, p in found if s is not None)]


def verify_checkpoint(path: str | Path) -> dict[str, Any]:
    """Check a checkpoint against its manifest and return the manifest.

    :param path: a checkpoint folder (``.../step_N``).
    :raises CorruptCheckpointError: naming the missing, truncated or altered file.
    """
    path = Path(path)
    manifest_path = path / MANIFEST
    if not manifest_path.is_file():
        raise CorruptCheckpointError(f"{manifest_path} is missing (partial checkpoint)")
    try:
        manifest = json.loads(manifest_path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CorruptCheckpointError(f"{manifest_path} is not valid JSON ({exc})") from None
    if not isinstance(manifest, dict) or not isinstance(manifest.get("files"), dict):
        raise CorruptCheckpointError(f"{manifest_path} has no 'files' table")
    if manifest.get("format") != FORMAT_VERSION:
        raise CorruptCheckpointError(
            f"{manifest_path} has format {manifest.get('format')!r}; this version reads "
            f"format {FORMAT_VERSION}"
        )
    for name in _FILES:
        entry = manifest["files"].get(name)
        file = path / name
        if entry is None:
            raise CorruptCheckpointError(f"{manifest_path} does not list {name}")
        if not file.is_file():
            raise CorruptCheckpointError(f"{file} is missing")
        size = file.stat().st_size
        if size != entry.get("bytes"):
            raise CorruptCheckpointError(
                f"{file} has {size} bytes, the manifest says {entry.get('bytes')} (truncated?)"
            )
        if _sha256(file) != entry.get("sha256"):
            raise CorruptCheckpointError(f"{file} does not match its SHA-256 (altered bytes)")
    return manifest


def latest_checkpoint(path: str | Path) -> Path:
    """The newest intact checkpoint under ``path``; damaged ones are skipped with a warning.

    :param path: a checkpoint folder (used as is, no fallback), a folder of checkpoints, or a
        run folder with a ``checkpoints`` sub-folder.
    :raises FileNotFoundError: if ``path`` does not exist or holds no checkpoint.
    :raises CorruptCheckpointError: if every checkpoint there is damaged.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"checkpoint directory {path} does not exist")
    if checkpoint_step(path) is not None or (path / MANIFEST).exists():
        verify_checkpoint(path)
        return path
    directory = path
    if not list_checkpoints(directory) and (path / "checkpoints").is_dir():
        directory = path / "checkpoints"
    candidates = list_checkpoints(directory)
    if not candidates:
        raise FileNotFoundError(
            f"no checkpoint in {path} (expected folders named {PREFIX}<step> with a {MANIFEST})"
        )
    problems = []
    for candidate in reversed(candidates):
        try:
            verify_checkpoint(candidate)
        except CorruptCheckpointError as exc:
            problems.append(str(exc))
            warnings.warn(
                f"skipping damaged checkpoint {candidate.name}: {exc}",
                CheckpointWarning,
                stacklevel=2,
            )
            continue
        return candidate
    raise CorruptCheckpointError(f"every checkpoint in {directory} is damaged: {problems[0]}")


# ------------------------------------------------------------------------------ directory lock
_LOCKS: dict[str, int] = {}


def _lock_directory(directory: Path) -> None:
    """Hold an exclusive lock on ``directory`` for this process (released when it exits)."""
    key = str(directory.resolve())
    if key in _LOCKS:
        return
    fd = os.open(directory / ".lock", os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        owner = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
        os.close(fd)
        raise ValueError(
            f"checkpoint directory {directory} is in use by another process (pid {owner}); "
            "one run per directory"
        ) from None
    os.ftruncate(fd, 0)
    os.pwrite(fd, str(os.getpid()).encode(), 0)
    _LOCKS[key] = fd


def _unlock_directory(directory: Path) -> None:
    fd = _LOCKS.pop(str(directory.resolve()), None)
    if fd is not None:
        fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)
