"""Checkpoint files of a run folder: atomic writes, safe reads, and the newest one that loads.

A checkpoint ``model_<k>.pt`` holds the state after iteration ``k`` (0-based). It is written to a
temporary ``.model_<k>.pt.*.tmp`` beside it, fsync'd, renamed into place and the folder fsync'd
(``mjav.cache.atomic_file``): a kill at any moment leaves either the previous files or the whole new
one, never a partial file under the real name. Only ``model_<integer>.pt`` names count as
checkpoints; ``model_best.pt`` or any other file in the folder is ignored.
"""
from __future__ import annotations

import os
import re
import time
from pathlib import Path
from typing import Any, BinaryIO, Callable

import torch

from mjav.cache import atomic_file
from mjav.errors import MjavError

CHECKPOINT_NAME = re.compile(r"^model_(\d+)\.pt$")
#: Temporary files of saves that never finished (the process was killed inside ``atomic_file``).
STALE_TEMPORARY = re.compile(r"^\.(model_\d+\.pt|config\.yaml)\..+\.tmp$")
#: The exported actor of a results folder (``train.shipped_weights.export_weights``), with ``config.yaml`` beside it.
EXPORTED_POLICY = "policy.pt"
#: Test hook: seconds to sleep after each chunk ``torch.save`` writes, so a test can kill inside a save.
PAUSE_ENV = "MJAV_TEST_SAVE_PAUSE"


class CheckpointError(MjavError, ValueError):
    """A checkpoint that cannot be read or does not fit the model."""


def load_checkpoint(path: str | Path, map_location: str | torch.device = "cpu") -> dict[str, Any]:
    """Read a checkpoint safely (``weights_only=True``: no arbitrary code is unpickled)."""
    try:
        return torch.load(path, map_location=map_location, weights_only=True)
    except FileNotFoundError:
        raise CheckpointError(f"checkpoint not found: {path}") from None
    except Exception as exc:  # noqa: BLE001 - a corrupt or unsafe file; say which, in one line
        raise CheckpointError(f"cannot read checkpoint {path}: {type(exc).__name__}: {_one_line(str(exc))} "
                              "(cut short, or not a checkpoint)") from None


def _one_line(message: str) -> str:
    """torch's reason in one line: the weights-only unpickler's own error, else the first sentence."""
    marker = "WeightsUnpickler error:"
    text = message.split(marker, 1)[1] if marker in message else message
    first = next((line.strip() for line in text.splitlines() if line.strip()), "")
    return first.split(". ", 1)[0].rstrip(".")[:200]


class _PausingFile:
    """A binary file whose writes sleep ``pause`` s each (the ``MJAV_TEST_SAVE_PAUSE`` test hook)."""

    def __init__(self, file: BinaryIO, pause: float) -> None:
        self.file, self.pause = file, pause

    def write(self, data: bytes) -> int:
        written = self.file.write(data)
        self.file.flush()
        time.sleep(self.pause)
        return written

    def flush(self) -> None:
        self.file.flush()


def save_checkpoint(state: dict[str, Any], path: str | Path) -> None:
    """Write ``state`` to ``path`` atomically (temporary file, fsync, rename, fsync of the folder)."""
    pause = float(os.environ.get(PAUSE_ENV) or 0.0)
    with atomic_file(Path(path)) as tmp:
        if pause > 0:
            with open(tmp, "wb") as f:
                torch.save(state, _PausingFile(f, pause))
        else:
            torch.save(state, tmp)


def checkpoint_files(folder: str | Path) -> list[Path]:
    """The folder's ``model_<k>.pt`` files, oldest (lowest k) first; other names are ignored."""
    found = [(int(m.group(1)), p) for p in Path(folder).iterdir() if p.is_file() and (m := CHECKPOINT_NAME.match(p.name))]
    return [p for _, p in sorted(found)]


def newest_readable(path: str | Path, map_location: str | torch.device = "cpu", note: Callable[[str], None] | None = None
                    ) -> tuple[Path | None, dict[str, Any] | None, list[tuple[Path, str]]]:
    """The checkpoint to continue (``--resume``): ``(file, its state, [(unreadable file, why), ...])``.

    ``path`` a file: that file (a CheckpointError if it cannot be read). ``path`` a folder: its newest
    ``model_<k>.pt`` that loads, each unreadable newer one reported through ``note`` in one line and
    left in place; ``(None, None, skipped)`` when no checkpoint loads.
    """
    path = Path(path)
    if path.is_file():
        return path, load_checkpoint(path, map_location), []
    if not path.is_dir():
        raise CheckpointError(f"{path}: no such checkpoint file or run folder")
    skipped: list[tuple[Path, str]] = []
    for candidate in reversed(checkpoint_files(path)):
        try:
            return candidate, load_checkpoint(candidate, map_location), skipped
        except CheckpointError as exc:
            why = str(exc).removeprefix(f"cannot read checkpoint {candidate}: ")
            skipped.append((candidate, why))
            if note is not None:
                note(f"skipping unreadable checkpoint {candidate.name} ({why}); using an older one")
    return None, None, skipped


def latest_checkpoint(path: str | Path) -> Path:
    """``path`` itself if a file, else the folder's highest ``model_<k>.pt`` (evaluation: no silent fallback;
    an unreadable one is reported by ``load_checkpoint``, and ``mjav-train --resume`` sets it aside), or,
    in a folder without any, its exported actor ``policy.pt`` (a results folder)."""
    path = Path(path)
    if path.is_file():
        return path
    found = checkpoint_files(path) if path.is_dir() else []
    if not found and (path / EXPORTED_POLICY).is_file():
        return path / EXPORTED_POLICY  # a results folder (train.campaign's export): its shipped actor
    if not found:
        raise CheckpointError(f"no checkpoint (model_<k>.pt or {EXPORTED_POLICY}) in {path}")
    return found[-1]


def set_aside(path: Path) -> Path:
    """Rename an unreadable checkpoint to ``<name>.broken[N]`` (kept for inspection; a resumed run would
    otherwise overwrite it when it reaches that iteration again)."""
    target, n = path.with_name(path.name + ".broken"), 1
    while target.exists():
        target, n = path.with_name(f"{path.name}.broken{n}"), n + 1
    os.replace(path, target)
    return target


def remove_stale_temporaries(folder: str | Path) -> list[Path]:
    """Delete the temporary files of saves that a kill interrupted (never a finished file); returns them."""
    stale = [p for p in Path(folder).iterdir() if p.is_file() and STALE_TEMPORARY.match(p.name)]
    for p in stale:
        p.unlink(missing_ok=True)
    return stale
