"""Chunk sizes: the benchmark's forward batch and reverse gradient with each device's block mapped k loads at a time.

`hpsjax.parallel.batch_map(..., chunk=k)` maps each device's block of loads k at a time (a loop over chunks inside
the compiled program; `vmap_in_chunks`). This script measures, on the benchmark's case (`experiments/benchmark.py`,
1024 loads x 10,000 steps by default, split over one XLA device per core), for each k of `--chunks` (0: the whole
block at once): the forward run and the reverse-mode gradient (`jax.grad`, `checkpoint=True`), timed in alternating
runs in one process, XLA's temporary memory of each compiled program, and the largest relative difference of the
per-load objectives from the whole block's (rounding only: each load is computed by the same code). The figures
of docs/performance.md, "Chunks within a device", come from it.

Usage: python experiments/chunk_sizes.py [--batch B] [--steps N] [--chunks 0,64,128,256,512] [--repeats R]
           [--no-gradient] [--quick] [--json OUT]
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import os
import sys
import time

if __name__ == "__main__":
    from hpsjax.parallel import configure_cpu

    configure_cpu()

import _common  # noqa: E402
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from benchmark import REVERSE_CHECKPOINT, BenchmarkCase, alternating_runs, cpu_model, sharded  # noqa: E402


def chunk_list(text: str) -> tuple[int, ...]:
    """argparse type: comma-separated chunk sizes, each an integer >= 0 (0: the whole block)."""
    try:
        sizes = tuple(int(part) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a comma-separated list of integers") from None
    if not sizes or any(k < 0 for k in sizes):
        raise argparse.ArgumentTypeError(f"'{text}': every chunk size must be an integer >= 0 (loads)")
    return sizes


def _temp_bytes(compiled) -> int | None:
    analysis = compiled.memory_analysis()
    return getattr(analysis, "temp_size_in_bytes", None) if analysis is not None else None


def measure(batch: int, steps: int, chunks: tuple[int, ...], repeats: int, gradient: bool) -> dict:
    base = BenchmarkCase(steps=steps)
    masses = sharded(jnp.asarray(base.sprung_masses(batch)))
    cases = {k: dataclasses.replace(base, chunk=k or None) for k in chunks}
    forward, reverse = {}, {}
    for k, case in cases.items():
        forward[k] = (jax.jit(case.batch_objective).lower(case.design, masses).compile(), (case.design, masses))
        if gradient:
            mean = dataclasses.replace(case, checkpoint=REVERSE_CHECKPOINT).mean_objective
            reverse[k] = (jax.jit(jax.grad(mean)).lower(case.design, masses).compile(), (case.design, masses))
    values = {k: np.asarray(jax.block_until_ready(f(*a))) for k, (f, a) in forward.items()}
    reference = values[chunks[0]]
    runs = alternating_runs({("forward", k): v for k, v in forward.items()}, repeats)
    if gradient:
        runs.update(alternating_runs({("gradient", k): v for k, v in reverse.items()}, repeats))
    rows = []
    for k in chunks:
        row = {
            "chunk": k,
            "forward_s": min(runs[("forward", k)]),
            "forward_runs_s": runs[("forward", k)],
            "forward_temp_bytes": _temp_bytes(forward[k][0]),
            "max_relative_difference": float(np.max(np.abs(values[k] / reference - 1.0))),
        }
        if gradient:
            row.update(
                gradient_s=min(runs[("gradient", k)]),
                gradient_runs_s=runs[("gradient", k)],
                gradient_temp_bytes=_temp_bytes(reverse[k][0]),
            )
        rows.append(row)
    return {
        "batch": batch,
        "steps": steps,
        "devices": jax.device_count(),
        "cpu": cpu_model(),
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "load_average_1min": os.getloadavg()[0],
        "reference_chunk": chunks[0],
        "rows": rows,
    }


def main(argv=None) -> int:
    p = _common.parser(__doc__.splitlines()[0])
    p.add_argument("--batch", type=int, default=None, help="number of loads (default 1024; 64 with --quick)")
    p.add_argument("--steps", type=int, default=None, help="RK4 steps of 1 ms (default 10000; 300 with --quick)")
    p.add_argument(
        "--chunks",
        type=chunk_list,
        default=None,
        help="chunk sizes to compare, the first the reference (default 0,64,128,256,512; 0,8,16 with --quick)",
    )
    p.add_argument("--repeats", type=int, default=3, help="alternating rounds (best of; default 3)")
    p.add_argument("--no-gradient", action="store_true", help="time the forward runs only")
    args = p.parse_args(argv)
    batch = (64 if args.quick else 1024) if args.batch is None else args.batch
    steps = (300 if args.quick else 10_000) if args.steps is None else args.steps
    chunks = args.chunks or ((0, 8, 16) if args.quick else (0, 64, 128, 256, 512))
    if batch < 1 or steps < 10 or args.repeats < 1:
        raise _common.ExperimentError(
            f"--batch = {batch} must be >= 1, --steps = {steps} >= 10 and --repeats = {args.repeats} >= 1"
        )
    _common.check_outputs(args)
    start = time.perf_counter()
    result = measure(batch, steps, chunks, 1 if args.quick else args.repeats, not args.no_gradient)
    result["wall_s"] = time.perf_counter() - start
    whole = result["rows"][0]
    say = functools.partial(print, file=sys.stderr)
    say(f"{batch} loads x {steps} steps on {result['devices']} device(s), chunk {whole['chunk']} the reference:")
    for row in result["rows"]:
        line = (
            f"  chunk {row['chunk']:>4}: forward {row['forward_s']:.3f} s "
            f"({whole['forward_s'] / row['forward_s']:.2f} x), temp {row['forward_temp_bytes'] / 1e6:.0f} MB"
        )
        if "gradient_s" in row:
            line += f"; gradient {row['gradient_s']:.3f} s, temp {row['gradient_temp_bytes'] / 1e6:.0f} MB"
        say(line + f"; max rel. difference {row['max_relative_difference']:.1e}")
    _common.write_json(args.json, result)
    return 0


if __name__ == "__main__":
    sys.exit(_common.run(main))
