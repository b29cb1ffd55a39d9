"""A study's finished chunks, kept in a folder beside its output so that an interrupted study resumes (docs/studies.md).

``study.nc.chunks/chunk-00003.json`` holds chunk 3 whole (written to a
temporary file, then renamed): the study's fingerprint (a hash of the
scenario file and of the field and coast data, every setting that changes
an answer, and the chunk layout), the chunk's number and its outcome as
exact JSON values. A resumed study takes a chunk only when its fingerprint
equals the new one, and refuses, naming the first setting that differs,
when it does not.
"""

from __future__ import annotations

import hashlib
import json
import os
import pathlib

from ..errors import ShiprouteError
from .outputs import write_text_whole

CHUNK_PATTERN = "chunk-*.json"


def chunk_folder(out) -> pathlib.Path:
    """The folder of ``out``'s chunks: ``study.nc`` keeps them in ``study.nc.chunks``."""
    out = pathlib.Path(out)
    return out.with_name(out.name + ".chunks")


def file_digest(path) -> str:
    """The SHA-256 of a file's bytes (hex), read in blocks."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def arrays_digest(arrays) -> str:
    """The SHA-256 of arrays' dtypes, shapes and bytes, in order (None entries count as absent)."""
    import numpy as np

    digest = hashlib.sha256()
    for array in arrays:
        if array is None:
            digest.update(b"none")
            continue
        array = np.ascontiguousarray(np.asarray(array))
        digest.update(f"{array.dtype.str}{array.shape}".encode())
        digest.update(array.tobytes())
    return digest.hexdigest()


class ChunkStore:
    """The finished chunks of one study in ``folder``, each with the study's ``fingerprint`` (name: value).

    ``resume``: chunks already there are reused when their fingerprint
    matches (else refused); without it they are removed and the study
    starts afresh.
    """

    def __init__(self, folder, fingerprint: dict, resume: bool = False):
        self.folder = pathlib.Path(folder)
        self.fingerprint = {str(k): v for k, v in fingerprint.items()}
        self.resume = bool(resume)
        self.reused = 0
        self.unreadable: list[str] = []

    def finished(self, layout: dict) -> dict:
        """Chunk number to outcome record for every matching chunk kept; ``layout`` joins the fingerprint."""
        self.fingerprint.update({str(k): v for k, v in layout.items()})
        if not self.resume:
            for path in self._paths():
                path.unlink(missing_ok=True)
            return {}
        records, self.unreadable = {}, []
        for path in self._paths():
            kept = self._read(path)
            if kept is not None:
                self._check(path, kept.get("fingerprint", {}))
                records[int(kept["chunk"])] = kept["outcome"]
        self.reused = len(records)
        return records

    def check_kept(self) -> None:
        """With ``resume``, refuse at once chunks whose settings differ (the chunk layout is checked later)."""
        if self.resume:
            for path in self._paths():
                kept = self._read(path)
                if kept is not None:
                    self._check(path, kept.get("fingerprint", {}), whole=False)

    def _paths(self) -> list[pathlib.Path]:
        return sorted(self.folder.glob(CHUNK_PATTERN)) if self.folder.is_dir() else []

    def _read(self, path: pathlib.Path) -> dict | None:
        try:
            kept = json.loads(path.read_text(encoding="utf-8"))
            int(kept["chunk"]), kept["outcome"]["entries"]
        except (OSError, ValueError, KeyError, TypeError):
            self.unreadable.append(path.name)  # solved again
            return None
        return kept

    def _check(self, path: pathlib.Path, kept: dict, whole: bool = True) -> None:
        for name, value in self.fingerprint.items():
            if kept.get(name) != value:
                raise ShiprouteError(
                    f"--resume: {path.parent}/ holds chunks of another study: {name} differs "
                    f"({_shown(kept.get(name))} then, {_shown(value)} now); run without --resume to start afresh"
                )
        extra = sorted(set(kept) - set(self.fingerprint))
        if whole and extra:
            raise ShiprouteError(f"--resume: {path.parent}/ holds chunks of another study: {extra[0]} differs")

    def write(self, index: int, outcome: dict) -> None:
        """Keep chunk ``index`` whole (a temporary file renamed into place)."""
        self.folder.mkdir(parents=True, exist_ok=True)
        record = {"fingerprint": self.fingerprint, "chunk": int(index), "outcome": outcome}
        write_text_whole(self.folder / f"chunk-{index:05d}.json", json.dumps(record), "study chunk")

    def remove(self) -> None:
        """Remove the chunks and their folder (the study's output holds them all now)."""
        if not self.folder.is_dir():
            return
        for path in self.folder.glob(CHUNK_PATTERN):
            path.unlink(missing_ok=True)
        try:
            os.rmdir(self.folder)
        except OSError:
            pass  # the folder holds something else of the user's


def _shown(value) -> str:
    if value is None:
        return "none"
    text = json.dumps(value)
    return text if len(text) <= 60 else text[:57] + "..."
