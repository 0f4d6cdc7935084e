"""Monte Carlo over vehicle loads, sharded across all JAX devices (the benchmark quarter car on an ISO 8608 C road).

Sprung masses are drawn from `hpsjax.design.LoadDistribution` (accumulators charged at the nominal 600 kg); each
load's ISO 2631-1 Wk-weighted RMS sprung acceleration is computed by `hpsjax.parallel.sharded_vmap`: the batch is
padded to a multiple of the device count and split over a one-dimensional `jax.sharding.Mesh`. The per-load values
are the same on any number of devices, and with any `--chunk` (each device maps its block that many loads at a
time: less memory, and on a CPU faster; 0 maps the block at once; default 256 on a CPU, 0 on a GPU). On one host
the script splits the CPU into one XLA device per core (`hpsjax.parallel.configure_cpu`;
`XLA_FLAGS=--xla_force_host_platform_device_count=N` overrides).

Several processes (`jax.distributed`): start every process with the same arguments plus its own
`--process-id I`, and `--coordinator HOST:PORT --num-processes N` (the arguments of `jax.distributed.initialize`;
HOST:PORT is process 0's address and a free port). The mesh then spans every process's devices, each process
computes its share of the loads and receives all per-load values; process 0 alone writes `--json`. On a cluster
whose scheduler JAX detects (SLURM, Open MPI, Kubernetes), `--distributed` takes all three from the environment
(docs/performance.md, "Several processes").

Usage: python experiments/montecarlo_loads.py [--loads N] [--steps N] [--chunk K] [--quick] [--json OUT]
           [--distributed | --coordinator HOST:PORT --num-processes N --process-id I]
"""

from __future__ import annotations

import sys
import time

if __name__ == "__main__":
    # one XLA host device per core, unless XLA_FLAGS already says otherwise
    from hpsjax.parallel import configure_cpu

    configure_cpu()

import _common  # noqa: E402
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from benchmark import CHUNK as CPU_CHUNK  # noqa: E402
from benchmark import BenchmarkCase  # noqa: E402  (the hpsjax side of the shared case)
from hpsjax import parallel  # noqa: E402


def main(argv=None) -> int:
    p = _common.parser(__doc__.splitlines()[0])
    p.add_argument("--loads", type=int, default=None, help="number of loads (default 1024; 66 with --quick)")
    p.add_argument("--steps", type=int, default=None, help="RK4 steps of 1 ms (default 10000; 400 with --quick)")
    p.add_argument(
        "--chunk",
        type=int,
        default=None,
        help="loads per chunk on each device (0: each device's block at once; default 256 on a CPU, as the "
        "benchmark, 0 on a GPU)",
    )
    p.add_argument(
        "--distributed",
        action="store_true",
        help="call jax.distributed.initialize() with the cluster's environment (e.g. SLURM)",
    )
    p.add_argument(
        "--coordinator",
        metavar="HOST:PORT",
        default=None,
        help="address of process 0's coordinator service (jax.distributed.initialize)",
    )
    p.add_argument("--num-processes", type=int, default=None, help="number of processes (with --coordinator)")
    p.add_argument("--process-id", type=int, default=None, help="this process's index, 0..N-1 (with --coordinator)")
    args = p.parse_args(argv)
    explicit = (args.coordinator, args.num_processes, args.process_id)
    if any(v is not None for v in explicit):
        if any(v is None for v in explicit):
            raise _common.ExperimentError("--coordinator, --num-processes and --process-id go together")
        if args.num_processes < 1 or not 0 <= args.process_id < args.num_processes:
            raise _common.ExperimentError(
                f"--process-id = {args.process_id} must be in [0, --num-processes = {args.num_processes})"
            )
        if args.distributed:
            raise _common.ExperimentError(
                "--distributed reads the cluster's environment; do not combine it with --coordinator"
            )
    if args.chunk is not None and args.chunk < 0:
        raise _common.ExperimentError(f"--chunk = {args.chunk} (loads) is outside the allowed range [0, inf)")
    loads = (66 if args.quick else 1024) if args.loads is None else args.loads
    steps = (400 if args.quick else 10_000) if args.steps is None else args.steps
    if loads < 1 or steps < 10:
        raise _common.ExperimentError(f"--loads = {loads} must be >= 1 and --steps = {steps} >= 10")
    _common.check_outputs(args)
    if args.coordinator is not None:
        jax.distributed.initialize(
            coordinator_address=args.coordinator, num_processes=args.num_processes, process_id=args.process_id
        )
    elif args.distributed:
        jax.distributed.initialize()
    case = BenchmarkCase(steps=steps)
    masses = case.sprung_masses(loads)
    mesh = parallel.batch_mesh()
    # a CPU device runs its block fastest in chunks (docs/performance.md); a GPU is filled by the whole block
    chunk = args.chunk if args.chunk is not None else (CPU_CHUNK if jax.default_backend() == "cpu" else 0)
    run = parallel.sharded_vmap(lambda m: case.objective(case.design, m), mesh, chunk=chunk or None)
    start = time.perf_counter()
    values = jax.block_until_ready(run(jnp.asarray(masses)))
    first_s = time.perf_counter() - start
    start = time.perf_counter()
    values = jax.block_until_ready(run(jnp.asarray(masses)))
    run_s = time.perf_counter() - start
    values = np.asarray(values)
    result = {
        "devices": jax.device_count(),
        "processes": jax.process_count(),
        "loads": loads,
        "padded_loads": parallel.padded_size(loads, mesh.size),
        "steps": steps,
        "chunk": chunk,
        "dt": case.dt,
        "sprung_mass_kg": _common.as_list(masses),
        "per_load_objective": _common.as_list(values),
        "mean": float(values.mean()),
        "p95": float(np.quantile(values, 0.95)),
        "max": float(values.max()),
        "compile_and_first_run_s": first_s,
        "run_s": run_s,
        "steps_per_s": loads * steps / run_s,
    }
    if jax.process_index() == 0:
        _common.write_json(args.json, result)
    return 0


if __name__ == "__main__":
    sys.exit(_common.run(main))
