"""Helpers shared by the test modules: configuration texts edited key by key, central finite differences.

Imported as `helpers` (pytest puts this folder on sys.path, the tests are not a package).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
BUMP = (CONFIGS / "bump.toml").read_text()


def edited(text: str, section: str, **changes) -> str:
    """`text` with keys of `[section]` replaced, added (value given) or removed (value None)."""
    lines = text.splitlines()
    start = lines.index(f"[{section}]")
    end = next((i for i in range(start + 1, len(lines)) if lines[i].startswith("[")), len(lines))
    body = [line for line in lines[start + 1 : end] if not any(re.match(rf"{key}\s*=", line) for key in changes)]
    body += [f"{key} = {value}" for key, value in changes.items() if value is not None]
    return "\n".join(lines[: start + 1] + body + lines[end:]) + "\n"


def central_difference(f, x, step):
    """Central finite differences of `f` at `x`: df/dx_i = (f(x + h_i e_i) - f(x - h_i e_i)) / (2 h_i).

    `x` is a float array (any shape), `step` a number or an array of x's shape; `f` returns an array (any shape).
    The result has shape f(x).shape + x.shape. Error O(h^2): in float64 a step of ~1e-5 relative to x balances
    truncation against rounding for smooth f.
    """
    x = np.asarray(x, dtype=float)
    steps = np.broadcast_to(np.asarray(step, dtype=float), x.shape)
    columns = []
    for i in np.ndindex(x.shape):
        e = np.zeros_like(x)
        e[i] = steps[i]
        columns.append((np.asarray(f(x + e), dtype=float) - np.asarray(f(x - e), dtype=float)) / (2 * steps[i]))
    out = np.stack(columns, axis=-1)
    return out.reshape(out.shape[:-1] + x.shape)
