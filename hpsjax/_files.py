"""Atomic output files: write to a temporary file beside the target, then rename it over the target.

A reader of the target sees the old file or the new one, never a partial one, and a failed or interrupted write
leaves no file behind. The temporary file gets the permissions the user's umask gives a new file (`mkstemp`
alone makes it 0600). `write_together` replaces several files (the JSON and the figure of one run) together or
not at all. Temporaries in progress are registered, so that a signal handler can remove them
(`remove_temporaries`) before the process exits.

Used by the `hpsjax` command line (`hpsjax.config`) and by the scripts in `optimise/` and `experiments/`.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import tempfile
import threading
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path

_LIVE: set[Path] = set()  # temporaries written now, for `remove_temporaries`
_LOCK = threading.Lock()
_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _temporary(target: Path) -> Path:
    handle, name = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    os.close(handle)
    path = Path(name)
    with _LOCK:
        _LIVE.add(path)
    os.chmod(path, 0o666 & ~_umask())
    return path


def _discard(path: Path) -> None:
    with _LOCK:
        _LIVE.discard(path)
    path.unlink(missing_ok=True)


def remove_temporaries() -> None:
    """Delete every temporary file still being written (called from signal handlers before exiting)."""
    with _LOCK:
        paths = list(_LIVE)
        _LIVE.clear()
    for path in paths:
        with contextlib.suppress(OSError):
            path.unlink()


@contextlib.contextmanager
def _signals_deferred() -> Iterator[None]:
    """Hold SIGINT and SIGTERM for the few microseconds of the renames, so a signal cannot split them."""
    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "pthread_sigmask"):
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def write_together(writers: Mapping[str | os.PathLike[str], Callable[[Path], None]]) -> None:
    """Write several files atomically as one: every target is replaced, or none is.

    Args:
        writers: target path -> function that writes the complete file to the temporary path it is given.
            Missing folders of the targets are created.

    Each file is first written to a temporary beside its target; only when all are complete are they renamed
    over their targets. Should a rename fail, the targets already replaced get their previous content back
    (kept as a hard link) or are removed if they did not exist.
    """
    targets = [Path(path) for path in writers]
    temporaries: dict[Path, Path] = {}
    backups: dict[Path, Path | None] = {}
    created: list[Path] = []  # folders made here, removed again (when empty) if the outputs are not written
    try:
        for target, write in zip(targets, writers.values(), strict=True):
            created += _missing_folders(target)
            target.parent.mkdir(parents=True, exist_ok=True)
            temporaries[target] = _temporary(target)
            write(temporaries[target])
        with _signals_deferred():
            for target in targets:
                backups[target] = None
                if len(targets) > 1 and target.exists():
                    backup = _temporary(target)
                    backup.unlink()
                    try:
                        os.link(target, backup)
                        backups[target] = backup
                    except OSError:
                        _discard(backup)
            replaced: list[Path] = []
            try:
                for target in targets:
                    os.replace(temporaries[target], target)
                    replaced.append(target)
            except BaseException:
                for target in replaced:
                    backup = backups[target]
                    with contextlib.suppress(OSError):
                        if backup is None:
                            target.unlink()
                        else:
                            os.replace(backup, target)
                raise
    except BaseException:
        for path in temporaries.values():
            _discard(path)
        for folder in sorted(set(created), key=lambda f: len(f.parts), reverse=True):
            with contextlib.suppress(OSError):
                folder.rmdir()  # only when empty
        raise
    finally:
        for path in [*temporaries.values(), *(b for b in backups.values() if b is not None)]:
            _discard(path)


def _missing_folders(target: Path) -> list[Path]:
    """The folders above `target` that do not exist yet (those `mkdir(parents=True)` will make)."""
    missing = []
    folder = Path(target).parent
    while not folder.exists() and folder != folder.parent:
        missing.append(folder)
        folder = folder.parent
    return missing


def existing_folder(target: Path) -> Path:
    """The nearest existing ancestor of `target`'s folder (the folders below it are created when `target` is
    written)."""
    folder = Path(target).parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    return folder


def atomic_write(path: str | os.PathLike[str], write: Callable[[Path], None]) -> Path:
    """Write one file atomically: `write(temporary)` writes it, then it is renamed to `path` (folders made)."""
    write_together({path: write})
    return Path(path)


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write `text` (UTF-8) atomically to `path`."""
    return atomic_write(path, lambda temporary: temporary.write_text(text, encoding="utf-8"))


__all__ = ["atomic_write", "atomic_write_text", "existing_folder", "remove_temporaries", "write_together"]


def _finite_or_null(value):
    """`value` with every non-finite float (NaN, +-inf, also NumPy's) replaced by None, recursively."""
    if isinstance(value, dict):
        return {k: _finite_or_null(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite_or_null(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def json_text(data, indent: int = 1) -> str:
    """`data` as standard JSON text: a NaN or an infinity (a diverged load of a Monte Carlo, a grid point) is
    written as null, which every JSON reader takes, not as Python's `NaN`, which none of them do; the warnings
    written beside it say what diverged."""
    return json.dumps(_finite_or_null(data), indent=indent, allow_nan=False) + "\n"
