"""Shared plumbing of the optimisation scripts: float64, and the scripts' argument parsing, one-line errors and
atomic outputs from `hpsjax._scripts` (the one place, shared with `experiments/_common.py`)."""

from __future__ import annotations

import jax

from hpsjax._scripts import ScriptError, check_outputs, parser, run, table, write_json

# Entry points choose float64 (the library never changes JAX's global configuration).
jax.config.update("jax_enable_x64", True)


def main_guard(main) -> int:
    """Run a script's `main()`, turning a bad input into one line on stderr and exit status 2."""
    return run(lambda argv: main() or 0)


__all__ = ["ScriptError", "check_outputs", "main_guard", "parser", "table", "write_json"]
