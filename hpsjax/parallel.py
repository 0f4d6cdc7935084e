"""Data parallelism over a batch axis with `jax.sharding`: Monte Carlo over loads, designs or road seeds.

A batch of independent simulations (one per sprung mass, say) is embarrassingly parallel. `batch_map(fn)` is
`vmap(fn)` with the batch split along a one-dimensional device mesh (axis `batch`): under `jax.shard_map` each
device runs `vmap(fn)` on its own block, with no communication. `sharded_vmap` pads the batch to a multiple of the
device count, lays it out with `NamedSharding(mesh, PartitionSpec("batch"))` and runs `jit(batch_map(fn))` on it.
The answers are those of one device (each simulation is computed by the same code on its own data).

Why `shard_map` and not `jit(vmap(fn))` on sharded inputs: XLA's SPMD partitioner does not partition an FFT along
its batch axes; it gathers the whole batch to every device before each FFT (the ISO 2631 Wk weighting,
`hpsjax.metrics.wk_weighted`), so every device weights every load and two devices were no faster than one on the
benchmark (measured: docs/performance.md). Under `shard_map` the partitioner is not involved.

On one host the CPU can be split into several XLA devices with
`XLA_FLAGS=--xla_force_host_platform_device_count=N` (set before JAX starts), which is how the batch uses all
cores; on GPU nodes and clusters call `jax.distributed.initialize()` first and the mesh spans every process's
devices (docs: docs/performance.md). `configure_cpu` sets that flag (and, if asked, LLVM's preferred vector width)
for a script before JAX starts.

Within a device, `chunk=k` maps the block k elements at a time (`jax.lax.map(..., batch_size=k)`: a loop over
chunks, each vmapped), so that the temporaries of one chunk, not of the whole block, are live: the Wk weighting's
zero-padded DFT buffers (about 330 kB per load at 10,000 steps) and the stored trajectories. Measured on the
benchmark (1024 loads x 10,000 steps, docs/performance.md): the compiled temporary memory 336 -> 84 MB forward and
509 -> 193 MB for the reverse gradient at k = 256, and the forward run 13-14 % faster on a CPU (the chunk's
buffers stay in cache and are not page-faulted afresh; `experiments/chunk_sizes.py`); on a GPU, where a large batch
fills the device, leave it None.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from hpsjax._checks import short_repr

BATCH_AXIS = "batch"

#: The most host devices `configure_cpu` sets up.
MAX_HOST_DEVICES = 4096

_DEVICE_FLAG = "--xla_force_host_platform_device_count"
_VECTOR_FLAG = "--xla_cpu_prefer_vector_width"


def configure_cpu(devices: int | None = None, vector_width: int | None = None) -> str:
    """Set this process's XLA CPU flags (`XLA_FLAGS`) before JAX starts; returns the resulting flags.

    - `devices` host devices (default: one per core, `os.cpu_count()`): XLA:CPU runs one device's work on one
      thread, so a batch sharded over the devices (`sharded_vmap`) uses every core.
    - `vector_width` bits for LLVM's preferred vector width (`None`, the default, leaves LLVM's choice, 256 bits
      on AVX-512 CPUs). 512-bit vectors made the quarter-car benchmark 1.1-1.3x faster on this project's Xeon,
      but with jax 0.10.2 they miscompile the vectorised `jnp.arctan`: at a batch of 64 it is wrong by up to 13x
      its value (found: the full vehicle's Magic Formula tyres gave Wk objectives off by 1e-3 to 20x under `vmap`;
      tests/test_parallel.py checks the default). Pass 512 only for models without arctan, and check the results.

    Flags already present in `XLA_FLAGS` are kept (the user's choice wins). The library never calls this itself:
    scripts do, first thing (`experiments/benchmark.py`, `experiments/montecarlo_loads.py`).

    Raises:
        RuntimeError: if JAX's backends are already initialised (the flags would be ignored).
        ValueError: for devices outside [1, MAX_HOST_DEVICES] or a vector width other than 128, 256 or 512.
        TypeError: for devices that is not an integer.
    """
    from jax._src import xla_bridge

    if devices is not None and (isinstance(devices, bool) or not isinstance(devices, (int, np.integer))):
        raise TypeError(f"devices = {short_repr(devices)} is not an integer: expected None or an integer in [1, 4096]")
    devices = (os.cpu_count() or 1) if devices is None else int(devices)
    # XLA builds every host device at start-up: 4096 take a second, 100,000 did not start within a minute
    if not 1 <= devices <= MAX_HOST_DEVICES:
        raise ValueError(f"devices = {devices} is outside the allowed range [1, {MAX_HOST_DEVICES}]")
    if vector_width is not None and (isinstance(vector_width, bool) or vector_width not in (128, 256, 512)):
        raise ValueError(f"vector_width = {vector_width!r} (bits) is not one of 128, 256, 512")
    flags = os.environ.get("XLA_FLAGS", "")
    wanted = {_DEVICE_FLAG: devices}
    if vector_width is not None:
        wanted[_VECTOR_FLAG] = vector_width
    missing = {name: value for name, value in wanted.items() if name not in flags}
    if missing and xla_bridge.backends_are_initialized():
        raise RuntimeError(
            "configure_cpu() must run before JAX starts its backends (before the first array or "
            "computation); XLA_FLAGS are read once"
        )
    flags = " ".join([flags.strip()] + [f"{name}={value}" for name, value in missing.items()]).strip()
    os.environ["XLA_FLAGS"] = flags
    return flags


def batch_mesh(devices: Sequence[jax.Device] | None = None) -> Mesh:
    """A one-dimensional mesh named `batch` over `devices` (default: all devices of all processes)."""
    devices = jax.devices() if devices is None else list(devices)
    if not devices:
        raise ValueError("devices = []: a batch mesh needs at least one device")
    other = next((d for d in devices if not isinstance(d, jax.Device)), None)
    if other is not None:
        raise TypeError(f"devices: {short_repr(other)} is not a jax.Device (take them from jax.devices())")
    return Mesh(np.asarray(devices), (BATCH_AXIS,))


def _check_mesh(mesh: Any) -> None:
    """`TypeError` unless `mesh` is a `jax.sharding.Mesh` with the one axis `batch` (`batch_mesh`)."""
    if not isinstance(mesh, Mesh):
        raise TypeError(f"mesh = {short_repr(mesh)} is not a jax.sharding.Mesh: build one with batch_mesh(devices)")
    if tuple(mesh.axis_names) != (BATCH_AXIS,) or mesh.size < 1:
        raise ValueError(
            f"mesh has axes {tuple(mesh.axis_names)} of {mesh.size} device(s): expected the one axis "
            f"{BATCH_AXIS!r} over at least one device (batch_mesh(devices))"
        )


def padded_size(n: int, n_devices: int) -> int:
    """The smallest multiple of `n_devices` that is >= n (n >= 1)."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
        raise TypeError(f"batch size n = {short_repr(n)} is not an integer: expected an integer >= 1")
    if n < 1:
        raise ValueError(f"batch size n = {n} is outside the allowed range [1, inf)")
    if isinstance(n_devices, bool) or not isinstance(n_devices, (int, np.integer)) or n_devices < 1:
        raise ValueError(f"n_devices = {n_devices!r} is outside the allowed range: an integer >= 1")
    return -(-n // n_devices) * n_devices


def pad_batch(tree, n_devices: int):
    """Pad every leaf's leading axis to a multiple of `n_devices` by repeating the last entry; returns (tree, n).

    Repeating a real entry (not zeros) keeps the padding physical, so it cannot produce NaNs or slow paths.
    """
    sizes = _leading_sizes(tree)
    if len(sizes) != 1:
        raise ValueError(
            f"the batch's leading sizes = {sorted(sizes)} (elements): every leaf needs the same leading axis "
            "of B >= 1 elements"
        )
    n = sizes.pop()
    pad = padded_size(n, n_devices) - n

    def extend(x):
        x = jnp.asarray(x)
        return x if pad == 0 else jnp.concatenate([x, jnp.repeat(x[-1:], pad, axis=0)])

    return jax.tree_util.tree_map(extend, tree), n


def shard_batch(tree, mesh: Mesh):
    """Place every leaf with its leading axis split over the mesh's `batch` axis (length a multiple of its size).

    Every process passes the same whole batch (host values); each process places only the slices of its own
    devices (`jax.make_array_from_callback`), so the same call works in one process and under
    `jax.distributed` with the mesh spanning every process's devices.
    """
    _check_mesh(mesh)
    sharding = NamedSharding(mesh, PartitionSpec(BATCH_AXIS))

    def place(x):
        x = np.asarray(x)
        return jax.make_array_from_callback(x.shape, sharding, lambda index: x[index])

    return jax.tree_util.tree_map(place, tree)


def _check_chunk(chunk: int | None) -> None:
    if chunk is not None and (isinstance(chunk, bool) or not isinstance(chunk, (int, np.integer)) or chunk < 1):
        raise ValueError(f"chunk = {chunk!r} (elements) is outside the allowed range: None or an integer in [1, inf)")


def _leading_sizes(batched) -> set[int]:
    """The leading sizes of the mapped arguments' leaves; `ValueError` for a leaf without an axis to map over."""
    leaves = jax.tree_util.tree_leaves(batched)
    scalar = next((leaf for leaf in leaves if np.ndim(leaf) == 0), None)
    if scalar is not None:
        raise ValueError(
            f"a mapped argument is a scalar ({short_repr(scalar)}): a batch has a leading axis of B elements "
            "(pass in_axes=None for an argument shared by the batch)"
        )
    return {np.shape(leaf)[0] for leaf in leaves}


def _check_in_axes(in_axes) -> None:
    """`ValueError` unless `in_axes` is 0, None, or a sequence of them (the batch is the leading axis)."""
    entries = (in_axes,) if in_axes is None or isinstance(in_axes, (int, np.integer)) else in_axes
    if not isinstance(entries, (tuple, list)) or any(
        a is not None and (isinstance(a, bool) or a != 0) for a in entries
    ):
        raise ValueError(
            f"in_axes = {short_repr(in_axes)}: 0, None, or one entry per positional argument, each 0 or None (the "
            "batch is the leading axis)"
        )


def _argument_axes(in_axes, n_args: int) -> tuple:
    _check_in_axes(in_axes)
    axes = (in_axes,) * n_args if in_axes is None or isinstance(in_axes, (int, np.integer)) else tuple(in_axes)
    if len(axes) != n_args or any(a not in (0, None) for a in axes):
        raise ValueError(
            f"in_axes = {in_axes!r}: 0, None, or one entry per positional argument ({n_args}), each 0 or None"
        )
    return axes


def vmap_in_chunks(fn: Callable, in_axes: int | None | Sequence[int | None] = 0, chunk: int | None = None) -> Callable:
    """`vmap(fn, in_axes)`, evaluated `chunk` batch elements at a time inside one compiled program.

    `jax.lax.map(..., batch_size=chunk)`: a loop over chunks, each vmapped, so that only one chunk's temporaries
    are live. A batch that is not a multiple of `chunk` is padded with copies of its last element (`pad_batch`;
    their outputs are dropped), so that the function compiles once, not once more for a remainder. Each element is
    computed by the same code, so the values are those of `vmap(fn)` to rounding (XLA compiles a chunk-sized
    program, whose vectorisation may differ in the last bit: 9e-16 on the benchmark); derivatives pass through
    the loop (the padding's outputs are dropped, so it contributes nothing). A batch of at most `chunk` elements,
    or `chunk=None`, is `vmap(fn)` itself.

    Args:
        fn: a function of one batch element, returning a pytree of arrays.
        in_axes: as in `batch_map` (0, None, or one entry per positional argument, 0 or None).
        chunk: elements per chunk (>= 1), or None for the whole batch at once.
    """
    _check_chunk(chunk)
    _check_in_axes(in_axes)
    if not callable(fn):
        raise TypeError(f"fn = {short_repr(fn)} is not callable: expected a function of one batch element")
    axes = int(in_axes) if isinstance(in_axes, (int, np.integer)) else in_axes if in_axes is None else tuple(in_axes)
    vmapped = jax.vmap(fn, in_axes=axes)
    if chunk is None:
        return vmapped

    def run(*args):
        axes = _argument_axes(in_axes, len(args))
        batched = tuple(x for a, x in zip(axes, args) if a == 0)
        sizes = _leading_sizes(batched)
        if len(sizes) > 1:
            raise ValueError(f"batched arguments' leading sizes = {sorted(sizes)} (elements) differ: must be equal")
        if not sizes or max(sizes) <= chunk:
            return vmapped(*args)

        def element(xs):
            xs = iter(xs)
            return fn(*(next(xs) if a == 0 else x for a, x in zip(axes, args)))

        n = max(sizes)
        padded, _ = pad_batch(batched, int(chunk))
        out = jax.lax.map(element, padded, batch_size=int(chunk))
        return jax.tree_util.tree_map(lambda y: y[:n], out)

    return run


def batch_map(
    fn: Callable,
    mesh: Mesh | None = None,
    in_axes: int | None | Sequence[int | None] = 0,
    chunk: int | None = None,
) -> Callable:
    """`vmap(fn, in_axes)` with the batch split over the mesh's devices: each device maps its own block.

    A function to call inside `jit` (and to differentiate: `jax.grad` and `jax.jvp` pass through `shard_map`).
    On a mesh of one device it is `vmap(fn, in_axes)` itself (`vmap_in_chunks` with `chunk`).

    Args:
        fn: a function of one batch element, returning a pytree of arrays.
        mesh: a one-dimensional mesh with axis `batch` (default `batch_mesh()`).
        in_axes: 0 (every positional argument batched along its leading axis) or one entry per positional
            argument, 0 (batched) or None (the same for every element, e.g. a design); as in `jax.vmap`.
        chunk: each device maps its block this many elements at a time (`vmap_in_chunks`: less memory, and
            faster on a CPU, measured in the module's docstring); None (default): the whole block at once.

    Returns:
        A function of the batched arguments returning the batched outputs (leading axis B). B must be a multiple
        of the mesh's size (`pad_batch` pads a batch).
    """
    mesh = batch_mesh() if mesh is None else mesh
    _check_mesh(mesh)
    mapped = vmap_in_chunks(fn, in_axes, chunk)
    if mesh.size == 1:
        return mapped

    def run(*args):
        axes = _argument_axes(in_axes, len(args))
        size = _leading_sizes(tuple(x for a, x in zip(axes, args) if a == 0))
        if any(n % mesh.size for n in size):
            raise ValueError(
                f"batch size = {sorted(size)} is not a multiple of the mesh's {mesh.size} devices "
                f"(pad it with pad_batch)"
            )
        specs = tuple(PartitionSpec(BATCH_AXIS) if a == 0 else PartitionSpec() for a in axes)
        # check_vma=False: the simulator's scan starts from constants (replicated) and carries per-element values
        return jax.shard_map(mapped, mesh=mesh, in_specs=specs, out_specs=PartitionSpec(BATCH_AXIS), check_vma=False)(
            *args
        )

    return run


def sharded_vmap(fn: Callable, mesh: Mesh | None = None, chunk: int | None = None) -> Callable:
    """`jit(batch_map(fn))` over the leading axis of its argument(s), sharded across the mesh; pads and unpads.

    Args:
        fn: a function of one batch element (pytree arguments allowed), returning a pytree of arrays.
        mesh: a one-dimensional mesh with axis `batch` (default `batch_mesh()`: every device of every process).
        chunk: each device maps its block this many elements at a time (`batch_map`); None: all at once.

    Returns:
        A function of batched arguments (leading axis B, any B >= 1) returning batched outputs (leading axis B).
        The compiled function is cached per padded batch shape. When the mesh spans several processes
        (`jax.distributed.initialize`), every process must call it with the same arguments; each computes its
        devices' share and every process receives the whole batch's outputs (as NumPy arrays, gathered with
        `jax.experimental.multihost_utils.process_allgather`).
    """
    mesh = batch_mesh() if mesh is None else mesh
    _check_mesh(mesh)
    sharding = NamedSharding(mesh, PartitionSpec(BATCH_AXIS))
    batched = jax.jit(batch_map(fn, mesh, chunk=chunk), in_shardings=sharding, out_shardings=sharding)
    several_processes = len({d.process_index for d in mesh.devices.flat}) > 1

    def run(*args):
        padded, n = pad_batch(args, mesh.size)
        out = batched(*shard_batch(padded, mesh))
        if several_processes:
            from jax.experimental import multihost_utils

            out = multihost_utils.process_allgather(out, tiled=True)
        return jax.tree_util.tree_map(lambda x: x[:n], out)

    run.compiled = batched  # for lowering, cost and memory analysis
    return run


def chunked_vmap(fn: Callable, chunk: int, *, progress: Callable[[int], None] | None = None) -> Callable:
    """`jit(vmap(fn))` over the leading axis of its argument(s) in chunks of a fixed size, on one device.

    A batch longer than `chunk` runs chunk by chunk, the last one padded by repeating its last entry (`pad_batch`),
    so that one shape compiles once and memory stays bounded (a grid of designs, a sweep over loads); a batch of at
    most `chunk` runs in one call of its own size. Returns NumPy arrays with the leading axis of the input.

    Args:
        fn: a function of one batch element (pytree arguments allowed), returning a pytree of arrays.
        chunk: the chunk size (>= 1).
        progress: called with the number of elements done after each chunk (e.g. a progress bar's `update`).
    """
    if chunk is None:
        raise ValueError("chunk = None: chunked_vmap needs an integer chunk size in [1, inf)")
    _check_chunk(chunk)
    if progress is not None and not callable(progress):
        raise TypeError(f"progress = {short_repr(progress)} is not callable: expected None or a function of a count")
    batched = jax.jit(jax.vmap(fn))

    def run(*args):
        sizes = _leading_sizes(args)
        if len(sizes) != 1 or min(sizes) < 1:
            raise ValueError(f"the arguments' leading sizes = {sorted(sizes)} (elements): must be one size >= 1")
        n = sizes.pop()
        parts = []
        for start in range(0, n, chunk):
            size = min(chunk, n - start)
            part = jax.tree_util.tree_map(lambda x, s=start: jnp.asarray(x)[s : s + chunk], args)
            if n > chunk:
                part = pad_batch(part, chunk)[0]
            out = batched(*part)
            parts.append(jax.tree_util.tree_map(lambda x, k=size: np.asarray(x)[:k], out))
            if progress is not None:
                progress(size)
        return jax.tree_util.tree_map(lambda *xs: np.concatenate(xs), *parts)

    return run


__all__ = [
    "BATCH_AXIS",
    "MAX_HOST_DEVICES",
    "batch_map",
    "batch_mesh",
    "chunked_vmap",
    "configure_cpu",
    "pad_batch",
    "padded_size",
    "shard_batch",
    "sharded_vmap",
    "vmap_in_chunks",
]
