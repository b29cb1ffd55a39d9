"""Output files (docs/cli.md, Outputs are safe): checked before solving, written whole, safe under Ctrl-C.

Three promises, kept here for every writer (JSON, GeoJSON, GPX, CSV, PNG):

* :func:`check_output_paths` refuses, before any work, an output path used
  twice, one that names an input, a folder, a non-regular file, or a place
  that cannot be written (a parent that is a file, ``/sys``...).
* :class:`PendingOutputs` writes each file to a temporary file in the same
  folder and renames all of them into place at the end (``os.replace`` is
  atomic), so a failure, or Ctrl-C, leaves the files of an earlier run as
  they were. :func:`write_whole` is the one-file form every writer uses.
* Ctrl-C (``shiproute_jax.interrupts``) waits for a rename in progress,
  then removes the temporaries registered here: the lock and the set of
  temporaries are shared with it.
"""

from __future__ import annotations

import os
import pathlib
import tempfile
from collections.abc import Callable, Iterable

from ..errors import ShiprouteError
from ..interrupts import commit_lock as _commit_lock
from ..interrupts import temporaries as _temporaries

# --------------------------------------------------------------------------
# Checks before any work


def resolved(path) -> str:
    """``path`` made absolute with links and ``..`` resolved, for comparing outputs."""
    return os.path.realpath(os.path.expanduser(os.fspath(path)))


def _nearest_existing(path: pathlib.Path) -> pathlib.Path:
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


def can_create_in(folder: pathlib.Path) -> str | None:
    """None when a file can be created in ``folder``, else the reason (tried for real)."""
    try:
        handle, probe = tempfile.mkstemp(prefix=".shiproute-probe-", dir=folder)
    except OSError as error:
        return error.strerror or type(error).__name__
    os.close(handle)
    try:
        os.unlink(probe)
    except OSError:
        pass
    return None


def check_writable(path, what: str) -> None:
    """Refuse, with one line naming ``what`` and the path, an output that cannot be written.

    Missing parent folders are fine (they are created when the file is
    written) as long as the nearest existing one is a folder that accepts
    new files.
    """
    target = pathlib.Path(resolved(path))
    shown = f"{what} {str(path)!r}"
    if target.is_dir():
        raise ShiprouteError(f"{shown} is a folder, not a file")
    if target.exists() and not target.is_file():
        raise ShiprouteError(f"{shown} exists and is not a regular file (a device or a pipe); give a file path")
    if target.is_file() and not os.access(target, os.W_OK):
        raise ShiprouteError(f"{shown} exists and is not writable")
    folder = _nearest_existing(target.parent)
    if not folder.is_dir():
        raise ShiprouteError(f"{shown}: {str(folder)!r} is a file, not a folder, so nothing can be written under it")
    reason = can_create_in(folder)
    if reason is not None:
        raise ShiprouteError(f"{shown}: cannot create files in folder {str(folder)!r} ({reason})")


def check_output_paths(outputs: Iterable[tuple[str, object]], inputs: Iterable[tuple[str, object]] = ()) -> None:
    """Check every output before solving: all different, none an input, each writable.

    ``outputs`` and ``inputs`` are ``(name, path)`` pairs, the name as the
    user knows it (``"--out"``, ``"the scenario"``); paths that are None are
    skipped. Paths are compared resolved, so ``a.json`` and ``./x/../a.json``
    are the same file.
    """
    taken: dict[str, str] = {}
    for name, path in inputs:
        if path is not None:
            taken.setdefault(resolved(path), name)
    seen_outputs: dict[str, str] = {}
    for name, path in outputs:
        if path is None:
            continue
        key = resolved(path)
        if key in seen_outputs:
            raise ShiprouteError(
                f"{seen_outputs[key]} and {name} name the same file {str(path)!r}: give each output its own path"
            )
        if key in taken:
            raise ShiprouteError(f"{name} {str(path)!r} is {taken[key]}: writing it would overwrite an input")
        seen_outputs[key] = name
        check_writable(path, name)


# --------------------------------------------------------------------------
# Writing whole files


def _file_mode(target: pathlib.Path) -> int:
    """The mode a new file gets (``0o666`` less the umask), or the existing file's."""
    try:
        return target.stat().st_mode & 0o7777
    except OSError:
        mask = os.umask(0)
        os.umask(mask)
        return 0o666 & ~mask


class PendingOutputs:
    """Output files staged in temporaries and renamed into place together.

    ``stage`` writes one file beside its target; ``commit`` renames every
    staged file into place (under the interrupt lock); anything not
    committed is removed when the ``with`` block ends, so an exception, or a
    failing writer, leaves every target as it was. With ``make_parents``,
    missing parent folders are created (the command line's behaviour);
    otherwise a missing folder is an error.
    """

    def __init__(self, make_parents: bool = False):
        self.make_parents = make_parents
        self._staged: list[tuple[str, str, str]] = []  # (temporary, target, the path as given)

    def __enter__(self) -> PendingOutputs:
        return self

    def __exit__(self, *exc_info) -> None:
        self.discard()

    def stage(self, path, write: Callable[[pathlib.Path], object], what: str) -> pathlib.Path:
        """Run ``write(temporary_path)`` for the output ``path``; an OSError names the path.

        Returns the final path.
        """
        target = pathlib.Path(resolved(path))
        shown = f"cannot write {what} file {str(path)!r}"
        if target.is_dir():
            raise ShiprouteError(f"{shown}: it is a folder")
        try:
            if self.make_parents:
                target.parent.mkdir(parents=True, exist_ok=True)
            with _commit_lock:
                handle, temporary = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".part", dir=target.parent)
                _temporaries.add(temporary)
            os.close(handle)
            os.chmod(temporary, _file_mode(target))
        except OSError as error:
            raise ShiprouteError(f"{shown}: {error.strerror or type(error).__name__}") from None
        try:
            write(pathlib.Path(temporary))
        except OSError as error:
            _remove(temporary)
            raise ShiprouteError(f"{shown}: {error.strerror or type(error).__name__}") from None
        except BaseException:
            _remove(temporary)
            raise
        self._staged.append((temporary, str(target), f"{what} file {str(path)!r}"))
        return target

    def stage_text(self, path, text: str, what: str, newline: str | None = None) -> pathlib.Path:
        """Stage ``text`` (UTF-8) as the output ``path``."""

        def write(temporary: pathlib.Path) -> None:
            with open(temporary, "w", encoding="utf-8", newline=newline) as handle:
                handle.write(text)

        return self.stage(path, write, what)

    def commit(self) -> None:
        """Rename every staged file into place; an interrupt waits until all are done."""
        with _commit_lock:
            while self._staged:
                temporary, target, shown = self._staged[0]
                try:
                    os.replace(temporary, target)
                except OSError as error:
                    raise ShiprouteError(f"cannot write {shown}: {error.strerror or type(error).__name__}") from None
                _temporaries.discard(temporary)
                self._staged.pop(0)

    def discard(self) -> None:
        """Remove every staged file not yet committed."""
        while self._staged:
            _remove(self._staged.pop()[0])


def _remove(temporary: str) -> None:
    with _commit_lock:
        _temporaries.discard(temporary)
    try:
        os.unlink(temporary)
    except OSError:
        pass


def write_whole(path, write: Callable[[pathlib.Path], object], what: str) -> pathlib.Path:
    """Write one output whole: ``write(temporary_path)``, then rename it to ``path``."""
    with PendingOutputs() as pending:
        target = pending.stage(path, write, what)
        pending.commit()
    return target


def write_text_whole(path, text: str, what: str, newline: str | None = None) -> pathlib.Path:
    """Write ``text`` (UTF-8) to ``path`` whole; an OS error is a one-line ShiprouteError."""
    with PendingOutputs() as pending:
        target = pending.stage_text(path, text, what, newline=newline)
        pending.commit()
    return target
