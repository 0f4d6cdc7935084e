"""Plumbing of the scripts in `optimise/` and `experiments/` (their `_common.py` re-export it): argument parsing,
one-line errors, atomic JSON and figure outputs. No physics here; the scripts choose float64 themselves.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from hpsjax._files import atomic_write, existing_folder, json_text


class ScriptError(Exception):
    """A user-facing failure: reported as one line on stderr with exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one readable line instead of usage + message
        self.exit(2, f"{self.prog}: error: {message}\n")


def parser(description: str, *, common: bool = True) -> argparse.ArgumentParser:
    """An argument parser (errors in one line, exit status 2) with the common options --json OUT, --plot DIR and
    --quick (`common=False`: without them, for a script with options of its own)."""
    p = _Parser(description=description)
    if not common:
        return p
    p.add_argument(
        "--json",
        metavar="OUT",
        type=Path,
        default=None,
        help="write the results as JSON to OUT (default: print them to stdout)",
    )
    p.add_argument(
        "--plot",
        metavar="DIR",
        type=Path,
        default=None,
        help="write the figure as a PNG into directory DIR (created if missing)",
    )
    p.add_argument("--quick", action="store_true", help="a reduced run (for tests and smoke checks)")
    return p


def positive_float(text: str) -> float:
    """argparse type: a finite float > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number > 0")
    return value


def _shown(path) -> str:
    """A path for a message, its last 60 characters (a name of thousands must not make a message of thousands)."""
    text = str(path)
    return text if len(text) <= 60 else "..." + text[-60:]


def _check_writable(option: str, path: Path, folder: Path) -> None:
    if not os.access(folder, os.W_OK | os.X_OK):  # found now, not after the run
        raise ScriptError(f"{option} {_shown(path)}: the folder {_shown(folder)} is not writable (permission denied)")


def check_outputs(args: argparse.Namespace, inputs: dict[str, str | os.PathLike[str] | None] | None = None) -> None:
    """Fail early (before the computation) when the output locations cannot be written, when the JSON would be
    the --plot folder or a figure in it, or when an output is one of the `inputs` (what it is -> path), which it
    would overwrite."""
    plot = getattr(args, "plot", None)
    for option, path in (("--json", args.json), ("--plot", plot)):
        if path is not None and "\0" in str(path):
            raise ScriptError(f"{option}: a file name cannot contain a NUL character")
        try:
            if path is not None:
                os.stat(existing_folder(path.resolve()))  # a name longer than the system allows
                path.exists()
        except OSError as error:
            raise ScriptError(f"{option} {_shown(path)}: {error.strerror or error}") from None
    if args.json is not None:
        if args.json.is_dir():
            raise ScriptError(f"--json {_shown(args.json)}: is a directory, expected a file name")
        # missing folders are created when the file is written (after the run), so a failed run leaves none
        folder = existing_folder(args.json.resolve())
        if not folder.is_dir():
            raise ScriptError(f"--json {_shown(args.json)}: {_shown(folder)} is not a directory")
        _check_writable("--json", args.json, folder)
        if plot is not None and (
            _same(args.json, plot) or (_same(args.json.parent, plot) and args.json.suffix.lower() == ".png")
        ):
            raise ScriptError(
                f"--json {_shown(args.json)}: is the --plot folder or a figure in it: give a file outside it"
            )
        for what, source in (inputs or {}).items():
            if source is not None and _same(args.json, Path(source)):
                raise ScriptError(
                    f"--json {_shown(args.json)}: is the {what}, an input, which the output would overwrite"
                )
    if plot is not None and plot.exists() and not plot.is_dir():
        raise ScriptError(f"--plot {_shown(plot)}: exists and is not a directory")
    if plot is not None:
        folder = existing_folder(plot.resolve() / "figure.png")
        if not folder.is_dir():
            raise ScriptError(f"--plot {_shown(plot)}: {_shown(folder)} is not a directory")
        _check_writable("--plot", plot, folder)
        from hpsjax.plot import PLOT_EXTRA, matplotlib_available

        if not matplotlib_available():
            raise ScriptError(f"--plot {_shown(plot)}: {PLOT_EXTRA}")


def _same(a: Path, b: Path) -> bool:
    """Whether two paths name the same file or folder (equal absolute paths, or one existing file)."""
    try:
        return os.path.abspath(a) == os.path.abspath(b) or (a.exists() and b.exists() and os.path.samefile(a, b))
    except (OSError, ValueError):
        return False


def write_json(path: Path | None, data: dict) -> None:
    """Write `data` atomically to `path` (temporary file + rename), or to stdout when `path` is None."""
    text = json_text(data)
    if path is None:
        sys.stdout.write(text)
        return

    def write(tmp):
        with open(tmp, "w") as f:
            f.write(text)

    atomic_write(path, write)


def save_figure(fig, directory: Path | None, name: str) -> Path | None:
    """Save a matplotlib figure atomically as DIR/name.png (small: 110 dpi); returns the path."""
    from hpsjax.plot import pyplot

    plt = pyplot()

    if directory is None:
        plt.close(fig)
        return None
    path = Path(directory) / f"{name}.png"
    atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=110))
    plt.close(fig)
    return path


def figure(ncols: int = 1, nrows: int = 1, width: float = 5.0, height: float = 3.6):
    """A matplotlib figure (Agg backend, no display needed) and its axes."""
    from hpsjax.plot import pyplot

    plt = pyplot()
    fig, axes = plt.subplots(nrows, ncols, figsize=(width * ncols, height * nrows), squeeze=False)
    return fig, axes.ravel()


def run(main: Callable[[Sequence[str] | None], int], argv: Sequence[str] | None = None) -> int:
    """Run a script's main, turning user-facing errors into one line on stderr and exit status 2."""
    try:
        return main(argv)
    except (ScriptError, ValueError, OSError) as error:
        prog = Path(sys.argv[0]).name
        sys.stderr.write(f"{prog}: error: {error}\n")
        return 2


def as_list(array) -> list:
    """A JSON-ready list of Python floats from an array."""
    import numpy as np

    return [float(v) for v in np.asarray(array, dtype=float).ravel()]


def table(rows: list[tuple], header: tuple) -> str:
    widths = [max(len(str(x)) for x in col) for col in zip(header, *rows)]
    line = "  ".join(f"{{:<{w}}}" for w in widths)
    out = [line.format(*header), line.format(*("-" * w for w in widths))]
    out += [line.format(*r) for r in rows]
    return "\n".join(out)


__all__ = [
    "ScriptError",
    "as_list",
    "check_outputs",
    "figure",
    "parser",
    "positive_float",
    "run",
    "save_figure",
    "table",
    "write_json",
]
