"""Benchmark: a Monte Carlo batch of quarter-car ride simulations, its design gradients, against SciPy and naive JAX.

The case (`experiments/benchmark_case.py`, shared by every implementation): the default quarter car, one
accumulator (valve 3 closed: the static topology `Strut(accumulators=1)`), BWR nitrogen with the energy equation
(`bwr-ee`), the linear damper network, an ISO 8608 class C road (seed 8608) at 20 m/s, 10 s at dt = 1 ms (10,000
RK4 steps), float64; a batch of sprung masses from `hpsjax.design.LoadDistribution` (seed 0), charged at the
nominal 600 kg. The objective of one load is the ISO 2631-1 Wk-weighted RMS sprung acceleration; the design
objective is its batch mean, differentiated with respect to the accumulator 1 volume and the damper 1 coefficient.

Timed (wall clock, this machine; run time = the best of the repeats after a warm-up call, compile time separately;
each gradient's ratio to the forward run is taken from alternating runs of both in the gradient's child process,
whose peak memory (VmHWM) is the gradient's own):
- hpsjax forward: the batch, `simulate(..., outputs=("body_acceleration",))` vmapped over the masses, sharded over
  the devices;
- naive JAX: `experiments/naive_jax.py` (flat state, autodiff thermodynamics, nothing tuned) on the same devices,
  and both again on one device, alternating;
- gradients: forward mode (`jax.jacfwd`, two tangents) and reverse mode (`jax.grad` through
  `simulate(..., checkpoint=REVERSE_CHECKPOINT)`); 16 design variables (`TwoAxleCase`: front and rear struts, 8
  variables each) in both modes;
- SciPy: the same model as a plain NumPy right-hand side in `scipy.integrate.solve_ivp` (RK45, max_step = dt), one
  load, the baseline a Python user would write;
- the full vehicle (`full_vehicle.defender_110`) against the quarter car, same batch, same process;
- accuracy: `wk_relative_error` of each method against hpsjax at dt/4;
- what bounds the forward run (`forward_bound`, keys `bound_*`): the fixed cost of a step (one load against a
  chunk), the speed-up from 512-bit vectors (instructions or memory traffic), the Wk weighting's share.

Usage: python experiments/benchmark.py [--batch B] [--steps N] [--quick] [--json OUT] [--plot DIR]
           [--reverse-batch B] [--grad16-batch B] [--full-vehicle-batch B] [--full-vehicle-only]
"""

from __future__ import annotations

import dataclasses
import functools
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

# The library runs the batch on every core: XLA:CPU gives one host device one thread, so the CPU is split into one
# device per core before JAX starts and the batch is sharded over them (`hpsjax.parallel.configure_cpu`). LLVM's
# vector width is left at its default: 512-bit vectors miscompile jnp.arctan (the full vehicle's tyres) in jax
# 0.10.2 (`configure_cpu`'s docstring). `--devices N`, `--vector-width W` or flags already in XLA_FLAGS take
# precedence. The naive version runs in the same process (the same compiler flags), on one device.
if __name__ == "__main__":
    from hpsjax.parallel import configure_cpu

    def _option(name, default):
        argv = sys.argv[1:]
        try:
            return int(argv[argv.index(name) + 1]) if name in argv[:-1] else default
        except ValueError:  # not an integer: argparse names it below
            return default

    try:
        configure_cpu(_option("--devices", None), _option("--vector-width", 0) or None)
    except ValueError as error:  # one line and exit status 2, as every bad option
        flag = "--vector-width" if "vector" in str(error) else "--devices"
        sys.stderr.write(f"{Path(sys.argv[0]).name}: error: argument {flag}: {error}\n")
        sys.exit(2)

import _common  # noqa: E402
import benchmark_case as bc  # noqa: E402
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from jax.sharding import NamedSharding, PartitionSpec  # noqa: E402

import naive_jax  # noqa: E402
from hpsjax import gas as gas_module  # noqa: E402
from hpsjax import metrics  # noqa: E402
from hpsjax.gas import DEFAULT_BWR, MOLAR_MASS, UNIVERSAL_GAS_CONSTANT, GasModel  # noqa: E402
from hpsjax.integrate import rk4_step  # noqa: E402
from hpsjax.parallel import BATCH_AXIS, batch_map, batch_mesh  # noqa: E402
from hpsjax.simulation import Excitation, derivatives, initial_state, make_setup, simulate  # noqa: E402
from hpsjax.strut import Strut  # noqa: E402
from hpsjax.vehicle import GRAVITY, QuarterCar  # noqa: E402


def _axes(in_axes, args):
    return (in_axes,) * len(args) if in_axes in (0, None) else tuple(in_axes)


def sharded(masses):
    """The batch laid out over all devices along the mesh axis `batch` (one device if it does not divide)."""
    if masses.shape[0] % jax.device_count():
        return jax.device_put(masses, jax.devices()[0])
    return jax.device_put(masses, NamedSharding(batch_mesh(), PartitionSpec(BATCH_AXIS)))


# Peak float64 rate assumed for this machine's CPU: AVX-512 with two FMA units per core, i.e. 2 x 8 lanes x 2 flops
# = 32 flop/cycle/core, at the nominal clock (no turbo).
FLOP_PER_CYCLE_FLOAT64 = 32
#: The checkpointing schedule of the reverse-mode gradients (`simulate(..., checkpoint=...)`); see
#: docs/performance.md for the measurements behind the choice.
REVERSE_CHECKPOINT = True
#: Loads per chunk when a device maps its block (`hpsjax.parallel.batch_map(chunk=...)`): hpsjax's batches run in
#: chunks of 256 (forward 13-14 % faster on a CPU, a quarter of the temporary memory: experiments/chunk_sizes.py,
#: docs/performance.md). The prototype is mapped whole, as written; the benchmark times it chunked as well
#: (`naive_chunked_*`).
CHUNK = 256
#: The forward runs timed only to show the chunking's share (each side with the other's mapping).
MAPPING_VARIANTS = ("hpsjax_unchunked", "naive_jax_chunked")
P = bc.PARAMETERS


def case_strut(**changes) -> Strut:
    """The benchmark's strut, built from `benchmark_case.PARAMETERS` (one accumulator: valve 3 is closed, so the
    static single-accumulator topology gives the same results without evaluating accumulator 2's gas)."""
    gas = GasModel(
        "bwr-ee", thermal_time_constant=P["thermal_time_constant"], ambient_temperature=P["ambient_temperature"]
    )
    fields = dict(
        piston_area=P["piston_area"],
        accumulator_volumes=jnp.asarray(P["accumulator_volumes"]),
        damper_coefficients=jnp.asarray(P["damper_coefficients"]),
        bypass_coefficients=jnp.asarray(P["bypass_coefficients"]),
        bypass_valves_open=jnp.asarray(P["bypass_valves_open"]),
        valve3_coefficient=P["valve3_coefficient"],
        valve3_open=P["valve3_open"],
        bump_travel=P["bump_travel"],
        rebound_travel=P["rebound_travel"],
        bump_stop_stiffness=P["bump_stop_stiffness"],
        bump_stop_transition=P["bump_stop_transition"],
        atmospheric_pressure=P["atmospheric_pressure"],
        gas=gas,
        damper_law="linear",
        accumulators=1,
    )
    fields.update(changes)
    return Strut(**fields)


def case_vehicle(sprung_mass) -> QuarterCar:
    return QuarterCar(
        sprung_mass=sprung_mass,
        unsprung_mass=P["unsprung_mass"],
        tyre_stiffness=P["tyre_stiffness"],
        tyre_damping=P["tyre_damping"],
        nominal_sprung_mass=bc.NOMINAL_SPRUNG_MASS,
    )


@dataclasses.dataclass
class BenchmarkCase:
    """The case of `benchmark_case` in hpsjax: road input, time step and strut; `sprung_masses(n)` draws the loads.

    checkpoint: the reverse-mode schedule of `simulate(..., checkpoint=...)` (False, True, "steps" or an int).
    devices: how many devices the batch is split over (`batch_map`); None: all (`sharded` places the batch).
    chunk: loads per chunk on each device (`batch_map(chunk=...)`); None: each device's block at once.
    """

    steps: int = bc.STEPS
    dt: float = bc.DT
    checkpoint: bool | str | int = False
    devices: int | None = None
    chunk: int | None = CHUNK

    def __post_init__(self):
        self.road = bc.road(self.steps, self.dt)
        z, zr = bc.road_input(self.steps, self.dt)
        self.road_height, self.road_rate = jnp.asarray(z)[None], jnp.asarray(zr)[None]
        self.excitation = Excitation(self.road_height, self.road_rate, jnp.zeros(2 * self.steps + 1))
        self.strut = case_strut()
        self.design = jnp.array(bc.DESIGN)

    def sprung_masses(self, n: int) -> np.ndarray:
        return bc.sprung_masses(n)

    def strut_for(self, design) -> Strut:
        return self.strut.replace(
            accumulator_volumes=jnp.stack([design[0], jnp.asarray(P["accumulator_volumes"][1])]),
            damper_coefficients=jnp.stack([design[1], jnp.asarray(P["damper_coefficients"][1])]),
        )

    def objective(self, design, sprung_mass):
        """Wk-weighted RMS sprung acceleration of one load, m/s^2 (hpsjax)."""
        trajectory = simulate(
            case_vehicle(sprung_mass),
            self.strut_for(design),
            self.excitation,
            self.dt,
            outputs=("body_acceleration",),
            checkpoint=self.checkpoint,
        )
        return metrics.wk_weighted_rms(trajectory.history["body_acceleration"][0], self.dt)

    def batch_map(self, fn, in_axes=0, *, chunked: bool = True):
        """`fn` of one load mapped over a batch on this case's devices (`hpsjax.parallel.batch_map`: each device
        maps its own block, in chunks of `self.chunk` loads unless `chunked=False`; every implementation is
        batched this way on the same devices). A batch that does not divide among the devices runs on one (as
        `sharded` places it)."""
        mesh = batch_mesh(jax.devices()[: self.devices])
        single = batch_mesh(jax.devices()[:1])
        chunk = self.chunk if chunked else None

        def run(*args):
            n = jax.tree_util.tree_leaves([a for a, axis in zip(args, _axes(in_axes, args)) if axis == 0])[0].shape[0]
            return batch_map(fn, mesh if n % mesh.size == 0 else single, in_axes, chunk)(*args)

        return run

    def batch_objective(self, design, sprung_masses):
        return self.batch_map(self.objective, in_axes=(None, 0))(design, sprung_masses)

    def mean_objective(self, design, sprung_masses):
        return jnp.mean(self.batch_objective(design, sprung_masses))


#: Wheelbase of the two-axle case, m (a Land Rover Defender 110: 2.794 m).
WHEELBASE = 2.794
#: The 16 design variables of the two-axle case, per axle (front, then rear): accumulator volumes V_1, V_2 (m^3),
#: damper coefficients c_1, c_2 (N s/m), bypass coefficients c_b1, c_b2 (N s/m), valve-3 coefficient c_3 (N s/m),
#: valve-3 opening s_3 (fraction).
DESIGN16_NAMES = tuple(
    f"{axle}_{name}" for axle in ("front", "rear") for name in ("V1", "V2", "c1", "c2", "cb1", "cb2", "c3", "s3")
)
DESIGN16 = (1.0e-4, 4.0e-4, 3000.0, 3000.0, 3000.0, 3000.0, 100.0, 0.5) * 2


@dataclasses.dataclass
class TwoAxleCase(BenchmarkCase):
    """Front and rear quarter cars, each with its own strut (both accumulators connected: valve 3 half open, the
    bypass valves half open, so that all 8 variables per strut act), the rear on the same road `WHEELBASE` later;
    the objective of one load is the sum of the two axles' Wk-weighted RMS sprung accelerations. The roll plane
    has one strut design for both sides, so the 16 variables are modelled as two axles."""

    def __post_init__(self):
        super().__post_init__()
        s = bc.SPEED * 0.5 * self.dt * np.arange(2 * self.steps + 1) - WHEELBASE
        self.rear_excitation = Excitation(
            jnp.asarray(self.road.height(s))[None],
            bc.SPEED * jnp.asarray(self.road.slope(s))[None],
            jnp.zeros(2 * self.steps + 1),
        )
        self.strut = case_strut(accumulators=2, bypass_valves_open=jnp.array([0.5, 0.5]))
        self.design = jnp.array(DESIGN16)

    def axle_strut(self, d) -> Strut:
        return self.strut.replace(
            accumulator_volumes=d[0:2],
            damper_coefficients=d[2:4],
            bypass_coefficients=d[4:6],
            valve3_coefficient=d[6],
            valve3_open=d[7],
        )

    def objective(self, design, sprung_mass):
        total = 0.0
        for d, excitation in ((design[:8], self.excitation), (design[8:], self.rear_excitation)):
            trajectory = simulate(
                case_vehicle(sprung_mass),
                self.axle_strut(d),
                excitation,
                self.dt,
                outputs=("body_acceleration",),
                checkpoint=self.checkpoint,
            )
            total = total + metrics.wk_weighted_rms(trajectory.history["body_acceleration"][0], self.dt)
        return total


# ---------------------------------------------------------------------------------------------------------------
# Timing helpers


def compile_and_time(fn, *args, repeats: int = 3):
    """(compile s, best run s, result, compiled) of jit(fn)(*args); one warm-up call before the repeats.

    The best of the repeats is reported: on a shared host the other runs measure the neighbours too.
    """
    start = time.perf_counter()
    compiled = jax.jit(fn).lower(*args).compile()
    compile_s = time.perf_counter() - start
    result = jax.block_until_ready(compiled(*args))
    return compile_s, min(time_runs(compiled, *args, repeats=repeats)), result, compiled


def time_runs(compiled, *args, repeats: int) -> list[float]:
    runs = []
    for _ in range(repeats):
        start = time.perf_counter()
        jax.block_until_ready(compiled(*args))
        runs.append(time.perf_counter() - start)
    return runs


def alternating_runs(compiled: dict, repeats: int, cpu_times: dict | None = None) -> dict:
    """{name: [run s, ...]}: each compiled function (name -> (function, args)) run once per round, `repeats`
    rounds, the order reversed every other round, so that every implementation sees the same minutes. With
    `cpu_times` (a dict), the process CPU time of each run is appended there too (on a loaded host the wall time
    also counts the waits for a core; the CPU time does not)."""
    runs = {name: [] for name in compiled}
    for name in compiled:
        if cpu_times is not None:
            cpu_times[name] = []
    for repeat in range(repeats):
        for name in list(compiled) if repeat % 2 == 0 else list(compiled)[::-1]:
            function, args = compiled[name]
            cpu = time.process_time()
            runs[name] += time_runs(function, *args, repeats=1)
            if cpu_times is not None:
                cpu_times[name].append(time.process_time() - cpu)
    return runs


def _xla_cost(fn, *args) -> np.ndarray:
    """XLA's cost analysis of jit(fn)(*args): (flops, transcendentals, bytes accessed)."""
    cost = jax.jit(fn).lower(*args).compile().cost_analysis()
    cost = cost[0] if isinstance(cost, list) else cost
    return np.array([float(cost.get(k, 0.0)) for k in ("flops", "transcendentals", "bytes accessed")])


def _per_load(cost: np.ndarray, batch: int, prefix: str = "") -> dict:
    flops, transcendentals, accessed = cost / batch
    return {
        f"{prefix}flops_per_step": flops,
        f"{prefix}transcendentals_per_step": transcendentals,
        f"{prefix}bytes_accessed_per_step": accessed,
    }


def rk4_step_cost(case: BenchmarkCase, batch: int) -> dict:
    """XLA's count of the floating-point work and memory traffic of one RK4 step of the batch, per load.

    The step is `hpsjax.integrate.rk4_step` on the state pytree; the library's scan runs the same arithmetic on a
    tuple of per-load scalars (with the constant states left out), which changes XLA's fusion and memory layout;
    the count here includes the stage sums of the constant states.
    """
    strut = case.strut

    def setup(m):
        s = make_setup(case_vehicle(m), strut)
        return s, initial_state(s)

    def step(s, y, zr):
        return rk4_step(lambda y, j: derivatives(s, y, zr[:, j], zr[:, j], 0.0, y.valves)[0], y, case.dt, 0, 1, 2)

    def batch_step(masses, zr):
        s, y = jax.vmap(setup)(masses)
        return jax.vmap(step, in_axes=(0, 0, None))(s, y, zr)

    def setup_only(masses, zr):
        s, y = jax.vmap(setup)(masses)
        return y

    masses = jnp.asarray(case.sprung_masses(batch))
    zr = case.road_height[:, :3]
    return _per_load(_xla_cost(batch_step, masses, zr) - _xla_cost(setup_only, masses, zr), batch)


#: The vector width the bound analysis compares with LLVM's default (256 bits on AVX-512 CPUs), bits.
WIDE_VECTORS = 512


def forward_bound(steps: int, chunk: int = CHUNK, repeats: int = 5, progress=print) -> dict:
    """What bounds the forward run, measured on one device (issue 19 item 4; keys `bound_*`).

    Three questions, each answered by runs alternating in this process:
    - dispatch: the scan alone (the RMS of the body acceleration instead of the Wk weighting) at one load against
      `chunk` loads. At one load a step costs what every step costs whatever the batch (XLA's while loop, its
      kernel launches and the thunk executor's bookkeeping): `bound_fixed_step_s`; its share of a step of a
      chunk is `bound_fixed_share`.
    - arithmetic or memory traffic: the scan alone at `chunk` loads compiled with `WIDE_VECTORS`-bit vectors
      (`xla_cpu_prefer_vector_width`, this executable only; the values must be equal) against LLVM's default. A
      loop bound by memory bandwidth would not run faster with wider vectors; one bound by its instructions would
      (`bound_vector512_speedup`). The library does not use them: XLA:CPU's 512-bit arctangent is miscompiled
      (docs/PERFORMANCE_NOTES.md, *Withdrawn*), and the prototype would gain as much.
    - the Wk weighting's share of the forward objective (`bound_wk_share`): the scan alone against the
      objective, both chunked as in the benchmark.
    """
    case = BenchmarkCase(steps=steps, devices=1, chunk=chunk)
    whole = BenchmarkCase(steps=steps, devices=1, chunk=None)
    device = jax.devices()[0]

    def scan_rms(c):
        def objective(design, sprung_mass):
            trajectory = simulate(
                case_vehicle(sprung_mass), c.strut_for(design), c.excitation, c.dt, outputs=("body_acceleration",)
            )
            return metrics.rms(trajectory.history["body_acceleration"][0])

        return c.batch_map(objective, in_axes=(None, 0))

    one = jax.device_put(jnp.asarray(case.sprung_masses(2)[:1]), device)
    block = jax.device_put(jnp.asarray(case.sprung_masses(chunk)), device)
    progress(f"what bounds the forward run: 1 and {chunk} loads x {steps} steps, {WIDE_VECTORS}-bit vectors ...")
    wide = {"xla_cpu_prefer_vector_width": WIDE_VECTORS}
    compiled = {
        "scan_one_load": (jax.jit(scan_rms(whole)).lower(case.design, one).compile(), (case.design, one)),
        "scan_chunk": (jax.jit(scan_rms(case)).lower(case.design, block).compile(), (case.design, block)),
        "scan_chunk_wide": (
            jax.jit(scan_rms(case)).lower(case.design, block).compile(compiler_options=wide),
            (case.design, block),
        ),
        "objective_chunk": (jax.jit(case.batch_objective).lower(case.design, block).compile(), (case.design, block)),
    }
    values = {name: np.asarray(jax.block_until_ready(f(*args))) for name, (f, args) in compiled.items()}
    runs = {name: min(times) for name, times in alternating_runs(compiled, repeats).items()}
    fixed, step = runs["scan_one_load"] / steps, runs["scan_chunk"] / steps
    out = {
        "bound_chunk": chunk,
        "bound_fixed_step_s": fixed,
        "bound_step_s_at_chunk": step,
        "bound_fixed_share": fixed / step,
        "bound_marginal_load_step_s": (step - fixed) / (chunk - 1),
        "bound_vector512_speedup": runs["scan_chunk"] / runs["scan_chunk_wide"],
        "bound_vector512_max_relative_difference": float(
            np.max(np.abs(values["scan_chunk_wide"] / values["scan_chunk"] - 1))
        ),
        "bound_wk_share": 1.0 - runs["scan_chunk"] / runs["objective_chunk"],
        "bound_runs_s": runs,
    }
    out["bound_summary"] = (
        f"arithmetic (instruction throughput): {WIDE_VECTORS}-bit vectors run the scan "
        f"{out['bound_vector512_speedup']:.2f} x faster, which a loop bound by memory bandwidth would not; "
        f"dispatch: {100 * out['bound_fixed_share']:.0f} % of a step at {chunk} loads is the fixed per-step cost "
        f"({fixed * 1e6:.2f} us per step at one load); the Wk weighting's DFT: "
        f"{100 * out['bound_wk_share']:.0f} % of the forward objective"
    )
    return out


def naive_step_cost(case: BenchmarkCase, batch: int) -> dict:
    """XLA's count of one RK4 step of the prototype (`naive_jax.rk4_step`), per load, as `rk4_step_cost` counts
    hpsjax's: the work the ratio of the two forward runs follows when the step is bound by its instructions."""
    height, rate = case.road_height[0, :3], case.road_rate[0, :3]

    def prepared(m):
        p = naive_jax.make_params(m)
        mass, static_volumes, offset = naive_jax.setup(p)
        return p, mass, offset, naive_jax.initial_state(p, static_volumes)

    def one_step(m):
        p, mass, offset, y = prepared(m)
        y_next, acc = naive_jax.rk4_step(y, 0, p, mass, offset, height, rate, case.dt)
        return jnp.sum(y_next) + acc

    def setup_only(m):
        p, mass, offset, y = prepared(m)
        return jnp.sum(y) + jnp.sum(mass) + offset

    masses = jnp.asarray(case.sprung_masses(batch))
    return _per_load(_xla_cost(jax.vmap(one_step), masses) - _xla_cost(jax.vmap(setup_only), masses), batch, "naive_")


def reference_step_cost(case: BenchmarkCase, masses, repeats: int = 5) -> dict:
    """Cost per RK4 step of the reference nitrogen model (`reference-ee`, Span et al. 2000) beside BWR's (`bwr-ee`).

    The benchmark's forward batch with only the gas model changed, both compiled first, then timed in alternating
    runs in this process (the host is shared: each pair sees the same load); the ratio is the best reference run
    over the best BWR run, the pairwise median beside it, with XLA's operation counts per step
    (`rk4_step_cost`) for a load-independent view. Key `reference_to_bwr_step_cost` (the goal: at most 3).
    """
    import copy

    compiled, cases = {}, {}
    for name in ("bwr-ee", "reference-ee"):
        cases[name] = copy.copy(case)
        gas = GasModel(name, thermal_time_constant=case.strut.gas.thermal_time_constant)
        cases[name].strut = case.strut.replace(gas=gas)
        compiled[name] = jax.jit(cases[name].batch_objective).lower(case.design, masses).compile()
    results = {name: jax.block_until_ready(c(case.design, masses)) for name, c in compiled.items()}
    runs = {name: [] for name in compiled}
    for _ in range(repeats):
        for name, c in compiled.items():
            start = time.perf_counter()
            jax.block_until_ready(c(case.design, masses))
            runs[name].append(time.perf_counter() - start)
    load_steps = masses.shape[0] * case.steps
    counts = {name: rk4_step_cost(c, min(masses.shape[0], 64)) for name, c in cases.items()}
    return {
        "reference_to_bwr_step_cost": min(runs["reference-ee"]) / min(runs["bwr-ee"]),
        "reference_step_cost_detail": {
            "bwr_s_per_load_step": min(runs["bwr-ee"]) / load_steps,
            "reference_s_per_load_step": min(runs["reference-ee"]) / load_steps,
            "pairwise_median_ratio": statistics.median(r / b for r, b in zip(runs["reference-ee"], runs["bwr-ee"])),
            "bwr_runs_s": runs["bwr-ee"],
            "reference_runs_s": runs["reference-ee"],
            "flops_per_step": {name: c["flops_per_step"] for name, c in counts.items()},
            "transcendentals_per_step": {name: c["transcendentals_per_step"] for name, c in counts.items()},
            "objective_relative_difference_max": float(
                jnp.max(jnp.abs(results["reference-ee"] / results["bwr-ee"] - 1))
            ),
        },
    }


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def nominal_clock_hz() -> float:
    """The CPU's nominal clock from /proc/cpuinfo (cpu MHz; under KVM the TSC rate)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("cpu MHz"):
                return float(line.split(":", 1)[1]) * 1e6
    except OSError:
        pass
    return float("nan")


# ---------------------------------------------------------------------------------------------------------------
# The SciPy baseline: the same model as a plain NumPy right-hand side

_CP0 = gas_module._CP0  # Jacobsen & Stewart (1973): the library's coefficients, not a copy of them


def _np_pressure(T, v):
    k, ru = DEFAULT_BWR, UNIVERSAL_GAS_CONSTANT / 1000.0
    rho = 1.0 / (MOLAR_MASS * v)
    e = np.exp(-k.gamma * rho**2)
    return 1000.0 * (
        rho * ru * T
        + (k.B0 * ru * T - k.A0 - k.C0 / T**2) * rho**2
        + (k.b * ru * T - k.a) * rho**3
        + k.a * k.alpha * rho**6
        + k.c * rho**3 / T**2 * (1 + k.gamma * rho**2) * e
    )


def _np_dpdt(T, v):
    k, ru = DEFAULT_BWR, UNIVERSAL_GAS_CONSTANT / 1000.0
    rho = 1.0 / (MOLAR_MASS * v)
    e = np.exp(-k.gamma * rho**2)
    return 1000.0 * (
        rho * ru
        + (k.B0 * ru + 2 * k.C0 / T**3) * rho**2
        + k.b * ru * rho**3
        - 2 * k.c * rho**3 / T**3 * (1 + k.gamma * rho**2) * e
    )


def _np_cv(T, v):
    k, r = DEFAULT_BWR, UNIVERSAL_GAS_CONSTANT / MOLAR_MASS
    n1, n2, n3, n4, n5, n6, n7, n8, n9 = _CP0
    u = n9 / T
    cp0 = (
        n1 / T**3 + n2 / T**2 + n3 / T + n4 + n5 * T + n6 * T**2 + n7 * T**3 + n8 * u**2 * np.exp(u) / np.expm1(u) ** 2
    )
    rho = 1.0 / (MOLAR_MASS * v)
    g = k.gamma * rho**2
    residual = 6 / T**3 * (k.C0 * rho - k.c / k.gamma * (1 - (1 + g / 2) * np.exp(-g))) * 1000.0 / MOLAR_MASS
    return r * (cp0 - 1.0) + residual


def scipy_body_acceleration(
    road, sprung_mass: float, steps: int, dt: float, design=bc.DESIGN, *, rtol: float = 1e-6, atol: float = 1e-9
):
    """Body acceleration at t = k dt, k < steps, from solve_ivp(RK45, max_step = dt); a NumPy right-hand side.

    The model's equations are written out here in NumPy (only the parameter values come from
    `benchmark_case.PARAMETERS`); the road is SciPy's natural cubic spline through the profile's samples.
    """
    from scipy.integrate import solve_ivp
    from scipy.interpolate import CubicSpline
    from scipy.optimize import brentq

    ms, mu, kt, area = sprung_mass, P["unsprung_mass"], P["tyre_stiffness"], P["piston_area"]
    patm, tau, ta = P["atmospheric_pressure"], P["thermal_time_constant"], P["ambient_temperature"]
    volumes = np.array([design[0], P["accumulator_volumes"][1]])
    dampers = np.array([design[1], P["damper_coefficients"][1]])
    bypass, bypass_open = np.array(P["bypass_coefficients"]), np.array(P["bypass_valves_open"])
    c3, s3 = P["valve3_coefficient"], P["valve3_open"]
    bump, rebound = P["bump_travel"], P["rebound_travel"]
    k_stop, e_stop = P["bump_stop_stiffness"], P["bump_stop_transition"]
    profile = CubicSpline(np.asarray(road.grid_distance), np.asarray(road.grid_height), bc_type="natural")

    def specific_volume(p):
        return brentq(lambda v: _np_pressure(ta, v) - p, 1e-4, 10.0, xtol=1e-16, rtol=1e-15)

    mass = volumes / specific_volume(patm + bc.NOMINAL_SPRUNG_MASS * GRAVITY / area)
    static_volumes = mass * specific_volume(patm + ms * GRAVITY / area)
    offset = (volumes.sum() - static_volumes.sum()) / area
    a2 = area**2
    g = a2 / dampers + bypass_open * a2 / bypass
    g3 = s3 * a2 / c3
    g2 = g3 * g[1] / (g3 + g[1]) if g3 + g[1] > 0 else 0.0

    def ramp(d):
        d = max(d, 0.0)
        return k_stop * (d**2 / (2 * e_stop) if d < e_stop else d - e_stop / 2)

    def rhs(t, y):
        z, zd, zu, zud = y[:4]
        V, T = y[4:6], y[6:8]
        pg = _np_pressure(T, V / mass)
        pc = (area * (zud - zd) + g[0] * pg[0] + g2 * pg[1]) / (g[0] + g2)
        flow = np.array([g[0] * (pc - pg[0]), g2 * (pc - pg[1])])
        xs = zu - z + offset
        f_strut = (pc - patm) * area + ramp(xs - bump) - ramp(-xs - rebound)
        zr = profile(bc.SPEED * t)
        f_tyre = max(kt * ((ms + mu) * GRAVITY / kt + zr - zu), 0.0)
        v = V / mass
        dT = (ta - T) / tau - T / _np_cv(T, v) * _np_dpdt(T, v) * (-flow / mass)
        return np.concatenate([[zd, f_strut / ms - GRAVITY, zud, (f_tyre - f_strut) / mu - GRAVITY], -flow, dT])

    y0 = np.concatenate([np.zeros(4), static_volumes, [ta, ta]])
    t_eval = dt * np.arange(steps)
    solution = solve_ivp(rhs, (0.0, t_eval[-1]), y0, method="RK45", max_step=dt, rtol=rtol, atol=atol, t_eval=t_eval)
    if not solution.success:
        raise RuntimeError(f"solve_ivp failed: {solution.message}")
    acceleration = np.array([rhs(t, y)[1] for t, y in zip(solution.t, solution.y.T)])
    return acceleration, solution.nfev


# ---------------------------------------------------------------------------------------------------------------
# Peak memory of the gradient, in a child process


GRADIENT_MODES = ("forward", "reverse", "forward16", "reverse16")


def _child_gradient(mode: str, batch: int, steps: int, repeats: int) -> dict:
    """Run in the child: compile the gradient and run it once (its peak memory, VmHWM, is read then), then time
    it alternately with the forward objective of the same case, so that the ratio of the two is taken under the
    same conditions."""
    case = TwoAxleCase(steps=steps) if mode.endswith("16") else BenchmarkCase(steps=steps)
    masses = sharded(jnp.asarray(case.sprung_masses(batch)))
    baseline = _vm_hwm()
    start = time.perf_counter()
    compiled = jax.jit(gradient_function(case, mode)).lower(case.design, masses).compile()
    compile_s = time.perf_counter() - start
    gradient = jax.block_until_ready(compiled(case.design, masses))
    peak = _vm_hwm()
    analysis = compiled.memory_analysis()
    temp = getattr(analysis, "temp_size_in_bytes", None) if analysis is not None else None
    forward = jax.jit(case.batch_objective).lower(case.design, masses).compile()
    jax.block_until_ready(forward(case.design, masses))
    gradient_runs, forward_runs = [], []
    for _ in range(repeats):
        gradient_runs += time_runs(compiled, case.design, masses, repeats=1)
        forward_runs += time_runs(forward, case.design, masses, repeats=1)
    return {
        "compile_s": compile_s,
        "run_s": min(gradient_runs),
        "forward_run_s": min(forward_runs),
        "gradient_runs_s": gradient_runs,
        "forward_runs_s": forward_runs,
        "gradient": [float(g) for g in gradient],
        "peak_rss_bytes": peak,
        "rss_before_bytes": baseline,
        "xla_temp_bytes": temp,
        "load_average_1min": os.getloadavg()[0],
    }


def _vm_hwm() -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) * 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def measure_in_child(mode: str, batch: int, steps: int, repeats: int) -> dict:
    """Compile time, run time and peak memory of the gradient in a fresh process (ru_maxrss of the child, and
    the child's own VmHWM), so that the parent's buffers do not count."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    out = subprocess.run(
        [
            sys.executable,
            __file__,
            "--child-gradient",
            mode,
            "--batch",
            str(batch),
            "--steps",
            str(steps),
            "--repeats",
            str(repeats),
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    if out.returncode != 0:
        return {"error": out.stderr.strip().splitlines()[-1] if out.stderr.strip() else f"exit {out.returncode}"}
    report = json.loads(out.stdout.strip().splitlines()[-1])
    after = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    # ru_maxrss of RUSAGE_CHILDREN is the largest child so far; it is this child's when it grew
    report["ru_maxrss_children_bytes"] = max(after, before) * 1024
    return report


def gradient_function(case: BenchmarkCase, mode: str):
    """The gradient of the batch-mean objective: forward mode (`jax.jacfwd`, one tangent per variable) or reverse
    mode (`jax.grad` through `simulate(..., checkpoint=REVERSE_CHECKPOINT)`)."""
    if mode not in GRADIENT_MODES:
        raise ValueError(f"gradient mode = {mode!r} is not one of {GRADIENT_MODES}")
    if mode.startswith("forward"):
        return jax.jacfwd(case.mean_objective)
    return jax.grad(dataclasses.replace(case, checkpoint=REVERSE_CHECKPOINT).mean_objective)


def reference_objective(steps: int, masses, refinement: int = 4) -> np.ndarray:
    """The tight reference of the objective: hpsjax at dt/refinement (refinement x N steps on the same road), its
    body acceleration taken at the benchmark's sample times t = k dt before the Wk weighting, so that only the
    integration error is compared."""
    fine = BenchmarkCase(steps=refinement * steps, dt=bc.DT / refinement)

    def objective(m):
        trajectory = simulate(case_vehicle(m), fine.strut, fine.excitation, fine.dt, outputs=("body_acceleration",))
        return metrics.wk_weighted_rms(trajectory.history["body_acceleration"][0, ::refinement], bc.DT)

    return np.asarray(jax.jit(jax.vmap(objective))(jnp.asarray(masses)))


def relative_error(values, reference) -> float:
    return float(np.max(np.abs(np.asarray(values) / np.asarray(reference)[: np.size(values)] - 1.0)))


def diffrax_batch_objective(case: BenchmarkCase):
    """The benchmark's batch objective integrated by diffrax (Kidger 2021, *On Neural Differential Equations*,
    the library `diffrax`) with the classical RK4 tableau at the constant step `case.dt` on hpsjax's own
    right-hand side (`hpsjax.simulation.derivatives`), the same road samples and the same outputs: what the
    standard JAX ODE library gives on the same model. `None` if diffrax is not installed (the `bench` extra)."""
    try:
        import diffrax
    except ImportError:
        return None

    class RK4(diffrax.AbstractERK):
        """The classical fourth-order Runge-Kutta method (the tableau of `hpsjax.integrate.rk4_step`)."""

        tableau = diffrax.ButcherTableau(
            a_lower=(np.array([0.5]), np.array([0.0, 0.5]), np.array([0.0, 0.0, 1.0])),
            b_sol=np.array([1.0, 2.0, 2.0, 1.0]) / 6.0,
            b_error=np.zeros(4),
            c=np.array([0.5, 0.5, 1.0]),
        )
        interpolation_cls = diffrax.ThirdOrderHermitePolynomialInterpolation.from_k

        def order(self, terms):
            return 4

    dt, n = case.dt, case.steps

    def objective(design, sprung_mass):
        setup = make_setup(case_vehicle(sprung_mass), case.strut_for(design))
        y0 = initial_state(setup)

        def rate(t, y, args):
            # the inputs are sampled at half steps t_k = k dt/2, and RK4 evaluates t, t + dt/2, t + dt
            k = jnp.round(2.0 * t / dt).astype(int)
            return derivatives(setup, y, case.road_height[:, k], case.road_rate[:, k], 0.0, y0.valves)

        solution = diffrax.diffeqsolve(
            diffrax.ODETerm(lambda t, y, args: rate(t, y, args)[0]),
            RK4(),
            t0=0.0,
            t1=n * dt,
            dt0=dt,
            y0=y0,
            saveat=diffrax.SaveAt(
                t0=True, steps=True, fn=lambda t, y, args: rate(t, y, args)[1]["body_acceleration"][0]
            ),
            stepsize_controller=diffrax.ConstantStepSize(),
            max_steps=n,
        )
        return metrics.wk_weighted_rms(solution.ys[:n], dt)

    return case.batch_map(objective, in_axes=(None, 0))


def convergence(steps: int, loads: int = 8) -> dict:
    """The benchmark objective's error at dt, dt/2 and dt/4 against hpsjax at dt/8 (first `loads` loads), and the
    observed orders log2(e(h)/e(h/2)): RK4's fourth order on the (enveloped, spline-interpolated) road."""
    masses = np.asarray(bc.sprung_masses(loads))
    reference = reference_objective(steps, masses, refinement=8)
    errors = {1: None, 2: None, 4: None}
    for refinement in errors:
        errors[refinement] = relative_error(reference_objective(steps, masses, refinement), reference)
    return {
        "wk_convergence_dt_s": [bc.DT / r for r in errors],
        "wk_convergence_relative_error": list(errors.values()),
        "wk_convergence_order": [float(np.log2(errors[r] / errors[2 * r])) for r in (1, 2)],
        "wk_convergence_reference": f"hpsjax at dt/8 = {bc.DT / 8:g} s, first {loads} loads",
    }


def grad16_benchmark(batch: int, steps: int, repeats: int = 3, progress=print) -> dict:
    """The 16-variable gradients of `TwoAxleCase` in forward and reverse mode, each in a child process."""
    out = {}
    for mode in ("forward16", "reverse16"):
        progress(f"hpsjax gradient, 16 variables ({mode[:-2]} mode, {batch} loads, in a child) ...")
        child = measure_in_child(mode, batch, steps, max(1, min(repeats, 3)))
        if "error" in child:
            out[f"grad16_{mode[:-2]}_mode_error"] = child["error"]
            continue
        prefix = f"grad16_{mode[:-2]}_mode"
        out.update(
            {
                f"{prefix}_s": child["run_s"],
                f"{prefix}_compile_s": child["compile_s"],
                f"{prefix}_runs_s": child["gradient_runs_s"],
                f"{prefix}_over_forward": child["run_s"] / child["forward_run_s"],
                f"{prefix}_peak_memory_bytes": child["peak_rss_bytes"],
                f"{prefix}_gradient": child["gradient"],
                f"{prefix}_load_average_1min": child["load_average_1min"],
            }
        )
    out.update(
        grad16_batch=batch,
        grad16_steps=steps,
        grad16_variables=list(DESIGN16_NAMES),
        grad16_case="two axles (front and rear quarter cars, own struts, rear on the same road "
        f"{WHEELBASE} m later), two accumulators, valve 3 and bypasses half open",
    )
    if "grad16_reverse_mode_peak_memory_bytes" in out:
        out["grad16_reverse_peak_memory_bytes"] = out["grad16_reverse_mode_peak_memory_bytes"]
    if "grad16_forward_mode_gradient" in out and "grad16_reverse_mode_gradient" in out:
        out["grad16_reverse_vs_forward_relative_difference"] = max(
            abs(r / f - 1)
            for r, f in zip(out["grad16_reverse_mode_gradient"], out["grad16_forward_mode_gradient"])
            if f != 0
        )
    return out


#: The checkpointing schedule of the full vehicle's reverse-mode gradient (`simulate(..., checkpoint=...)`): one
#: state per step ("steps"), not the two-level schedule: at 64 loads x 10,000 steps its 48-float states take
#: 0.25 GB, and it has one copy of the step fewer to compile and no extra forward pass (one device, alternating:
#: compile 23.4 against 25.7 s CPU, run 12.4 against 14.8 s CPU, gradients equal to 3e-14; docs/performance.md).
FULL_VEHICLE_CHECKPOINT = "steps"


def per_step_cost(objective_at, *args) -> dict:
    """XLA's count of one step of a simulation, per element of the batch `args[-1]`: the compiled program of
    `objective_at(2)` (a two-step scan: XLA keeps the loop and counts its body once) less that of `objective_at(1)`
    (a one-step scan, whose loop XLA removes), so that the setup and the loop's one body cancel; the objective's
    metric must not depend on the number of steps (a sum does; the Wk weighting's DFT length does not). For the
    benchmark's quarter car it agrees with `rk4_step_cost` to 1 % (tests/test_benchmark.py)."""
    step = _xla_cost(objective_at(2), *args) - _xla_cost(objective_at(1), *args)
    return _per_load(step, np.shape(args[-1])[0])


def full_vehicle_speed(batch: int, steps: int, repeats: int = 3, progress=print) -> dict:
    """Load-steps per second of the full vehicle against the quarter car, same batch, same devices, same process,
    alternating runs; and the compile time of the full vehicle's `jit(grad)`.

    The full vehicle: `full_vehicle.defender_110()` (four 4S4 struts with both accumulators connected, Magic
    Formula tyres with relaxation) driven by the preview driver (`hpsjax.driver.PreviewDriver`) along the ISO
    3888-1 lane change's path on the correlated two-track ISO 8608 class C road at `SPEED`; objective the Wk RMS
    heave acceleration. Two quarter cars beside it: one corner of the full vehicle (its front strut, tyre and
    unsprung mass, under the front corner's load: `quarter_car_steps_per_s`, the like-for-like step), and the
    benchmark's own quarter car (one accumulator, valve 3 closed: `benchmark_quarter_car_steps_per_s`). The load
    spread of the benchmark scales the sprung masses. The gradient: `jax.grad` of the batch-mean objective with
    respect to the accumulator volumes, reverse mode (`checkpoint=FULL_VEHICLE_CHECKPOINT`), compiled once.
    """
    from hpsjax import full_vehicle as fv
    from hpsjax.driver import PreviewDriver
    from hpsjax.manoeuvre import double_lane_change_course
    from hpsjax.road import two_track_iso8608

    vehicle0, strut = fv.defender_110()
    left, right = two_track_iso8608("C", bc.SPEED * steps * bc.DT + vehicle0.wheelbase + 5.0, 1.486, seed=bc.ROAD_SEED)
    path = double_lane_change_course().path

    def excitation_of(n):
        return fv.road_excitation(vehicle0, bc.DT, n, bc.SPEED, left, right, driver=PreviewDriver(), path=path)

    excitation = excitation_of(steps)
    scale = jnp.asarray(bc.sprung_masses(batch) / bc.NOMINAL_SPRUNG_MASS)  # the same load spread, whole body

    def full_objective(volumes, factor, checkpoint=False, excitation=excitation, metric=metrics.wk_weighted_rms):
        vehicle = vehicle0.replace(sprung_mass=vehicle0.sprung_mass * factor, nominal_sprung_mass=vehicle0.sprung_mass)
        trajectory = simulate(
            vehicle,
            strut.replace(accumulator_volumes=volumes),
            excitation,
            bc.DT,
            outputs=("body_acceleration",),
            checkpoint=checkpoint,
        )
        return metric(trajectory.history["body_acceleration"][0], bc.DT)

    # one corner of the full vehicle: the front strut, tyre and wheel under the front corner's static load
    corner_mass = float(vehicle0.strut_load(vehicle0.sprung_mass)[0]) / GRAVITY
    corner = QuarterCar(
        sprung_mass=corner_mass,
        unsprung_mass=float(np.ravel(vehicle0.unsprung_mass)[0]),
        tyre_stiffness=float(np.ravel(vehicle0.tyre_stiffness)[0]),
        tyre_damping=float(np.ravel(vehicle0.tyre_damping)[0]),
        nominal_sprung_mass=corner_mass,
    )

    def corner_excitation_of(full_excitation):
        n = full_excitation.road_height.shape[-1]
        return Excitation(full_excitation.road_height[:1], full_excitation.road_rate[:1], jnp.zeros(n))

    def corner_objective(volumes, factor, excitation=excitation, metric=metrics.wk_weighted_rms):
        trajectory = simulate(
            corner.replace(sprung_mass=corner_mass * factor),
            strut.replace(accumulator_volumes=volumes),
            corner_excitation_of(excitation),
            bc.DT,
            outputs=("body_acceleration",),
        )
        return metric(trajectory.history["body_acceleration"][0], bc.DT)

    volumes = jnp.asarray(strut.accumulator_volumes, dtype=float)
    case = BenchmarkCase(steps=steps)
    factors, masses = sharded(scale), sharded(jnp.asarray(case.sprung_masses(batch)))
    progress(f"full vehicle against the quarter car, {batch} loads x {steps} steps ...")
    start = time.perf_counter()
    full = jax.jit(case.batch_map(full_objective, in_axes=(None, 0))).lower(volumes, factors).compile()
    full_compile_s = time.perf_counter() - start
    compiled = {
        "full_vehicle": (full, (volumes, factors)),
        "quarter_car": (
            jax.jit(case.batch_map(corner_objective, in_axes=(None, 0))).lower(volumes, factors).compile(),
            (volumes, factors),
        ),
        "benchmark_quarter_car": (
            jax.jit(case.batch_objective).lower(case.design, masses).compile(),
            (case.design, masses),
        ),
    }
    objective = {name: np.asarray(jax.block_until_ready(f(*a))) for name, (f, a) in compiled.items()}
    if not np.all(np.isfinite(objective["full_vehicle"])):
        raise RuntimeError("the full vehicle's benchmark run is not finite")
    cpu = {}
    runs = alternating_runs(compiled, repeats, cpu)
    load_runs = os.getloadavg()[0]
    progress("full vehicle: jit(grad) compile ...")
    start = time.perf_counter()
    gradient = (
        jax.jit(
            jax.grad(
                lambda v, f: jnp.mean(
                    case.batch_map(lambda w, x: full_objective(w, x, FULL_VEHICLE_CHECKPOINT), in_axes=(None, 0))(v, f)
                )
            )
        )
        .lower(volumes, factors)
        .compile()
    )
    grad_compile_s = time.perf_counter() - start
    progress("full vehicle: gradient runs, alternating with the forward run ...")
    if not np.all(np.isfinite(np.asarray(jax.block_until_ready(gradient(volumes, factors))))):
        raise RuntimeError("the full vehicle's benchmark gradient is not finite")
    grad_runs = alternating_runs(
        {"gradient": (gradient, (volumes, factors)), "forward": compiled["full_vehicle"]}, repeats
    )
    rate = {name: batch * steps / min(t) for name, t in runs.items()}
    # the work of a step as XLA counts it, full vehicle and corner (one device, the whole batch vmapped; the sum
    # of the accelerations for the metric, whose cost does not depend on the number of steps as the Wk DFT's does)
    one_device = jax.device_put(scale, jax.devices()[0])

    def summed(a, dt):
        return jnp.sum(a)

    work = {
        name: per_step_cost(
            lambda n, f=f: jax.vmap(
                functools.partial(f, excitation=excitation_of(n), metric=summed), in_axes=(None, 0)
            ),
            volumes,
            one_device,
        )
        for name, f in (("full_vehicle", full_objective), ("quarter_car", corner_objective))
    }
    return {
        "full_vehicle_flops_per_step": work["full_vehicle"]["flops_per_step"],
        "full_vehicle_transcendentals_per_step": work["full_vehicle"]["transcendentals_per_step"],
        "quarter_car_flops_per_step": work["quarter_car"]["flops_per_step"],
        "quarter_car_transcendentals_per_step": work["quarter_car"]["transcendentals_per_step"],
        "full_vehicle_over_quarter_car_flops_per_step": work["full_vehicle"]["flops_per_step"]
        / work["quarter_car"]["flops_per_step"],
        "full_vehicle_batch": batch,
        "full_vehicle_steps": steps,
        "full_vehicle_steps_per_s": rate["full_vehicle"],
        "quarter_car_steps_per_s": rate["quarter_car"],
        "benchmark_quarter_car_steps_per_s": rate["benchmark_quarter_car"],
        "full_vehicle_step_over_quarter_car_step": rate["quarter_car"] / rate["full_vehicle"],
        "full_vehicle_step_over_benchmark_quarter_car_step": rate["benchmark_quarter_car"] / rate["full_vehicle"],
        "full_vehicle_step_over_quarter_car_step_cpu_time": min(cpu["full_vehicle"]) / min(cpu["quarter_car"]),
        "full_vehicle_runs_s": runs["full_vehicle"],
        "full_vehicle_cpu_s": cpu["full_vehicle"],
        "quarter_car_cpu_s": cpu["quarter_car"],
        "quarter_car_runs_s": runs["quarter_car"],
        "benchmark_quarter_car_runs_s": runs["benchmark_quarter_car"],
        "full_vehicle_compile_s": full_compile_s,
        "full_vehicle_grad_compile_s": grad_compile_s,
        # the gradient's load-steps per second (reverse mode, one backward pass per batch) and its cost in forward
        # runs of the same alternation
        "full_vehicle_grad_steps_per_s": batch * steps / min(grad_runs["gradient"]),
        "full_vehicle_grad_over_forward": min(grad_runs["gradient"]) / min(grad_runs["forward"]),
        "full_vehicle_grad_runs_s": grad_runs["gradient"],
        "full_vehicle_grad_checkpoint": repr(FULL_VEHICLE_CHECKPOINT),
        "full_vehicle_mean_objective": float(np.mean(objective["full_vehicle"])),
        "full_vehicle_case": "full_vehicle.defender_110() (four 4S4 struts, both accumulators, Magic Formula tyres), "
        "preview driver on the ISO 3888-1 path, two-track ISO 8608 C (seed 8608) at 20 m/s; quarter_car: one front "
        "corner of it (same strut, tyre, wheel, corner load); benchmark_quarter_car: the benchmark's case; objective "
        "Wk RMS heave acceleration; gradient w.r.t. the accumulator volumes, reverse mode",
        "full_vehicle_load_average_1min": load_runs,
        "full_vehicle_grad_load_average_1min": os.getloadavg()[0],
    }


# ---------------------------------------------------------------------------------------------------------------


def run_benchmark(
    batch: int,
    steps: int,
    *,
    repeats: int = 3,
    scipy_loads: int = 1,
    reverse_batch: int | None = None,
    grad16_batch: int = 128,
    reference_loads: int = 64,
    convergence_loads: int = 8,
    progress=print,
) -> dict:
    case = BenchmarkCase(steps=steps)
    reverse_batch = batch if reverse_batch is None else reverse_batch
    one_device = jax.device_put(jnp.asarray(case.sprung_masses(batch)), jax.devices()[0])
    masses = sharded(one_device)
    out = {
        "batch": batch,
        "steps": steps,
        "dt": case.dt,
        "device_count": jax.device_count(),
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "jax_version": jax.__version__,
        "cpu": cpu_model(),
        "cpu_cores": os.cpu_count(),
        "load_average_1min": os.getloadavg()[0],
    }

    progress(f"reference: hpsjax at dt/4, {min(batch, reference_loads)} loads ...")
    reference = reference_objective(steps, np.asarray(one_device)[:reference_loads])
    errors = {}

    def implementations_of(c: BenchmarkCase) -> dict:
        def naive_objective(m):
            return naive_jax.objective(m, c.road_height[0], c.road_rate[0], c.dt)

        # the prototype as written: each device's block mapped at once
        naive = c.batch_map(naive_objective, chunked=False)
        found = {"hpsjax": (c.batch_objective, (c.design,)), "naive_jax": (naive, ())}
        if c.chunk is not None:
            # each side with the other's mapping, so that the chunking's share of the ratio is on record
            found["hpsjax_unchunked"] = (c.batch_map(c.objective, in_axes=(None, 0), chunked=False), (c.design,))
            found["naive_jax_chunked"] = (c.batch_map(naive_objective), ())
        diffrax_fn = diffrax_batch_objective(c)
        if diffrax_fn is not None:
            found["diffrax_rk4"] = (diffrax_fn, (c.design,))
        return found

    implementations = implementations_of(case)
    diffrax_fn = implementations.get("diffrax_rk4", (None,))[0]
    if diffrax_fn is None:
        out["diffrax"] = "not installed (pip install -e '.[bench]')"
    # every implementation compiled first, then timed in alternating runs (the same minutes of a shared host):
    # on the same devices (the batch sharded the same way) and again all on one device
    progress(f"compiling {', '.join(implementations)} ...")
    compiled, compile_s, values = {}, {}, {}
    for name, (fn, args) in implementations.items():
        start = time.perf_counter()
        compiled[name] = jax.jit(fn).lower(*args, masses).compile()
        compile_s[name] = time.perf_counter() - start
        values[name] = np.asarray(jax.block_until_ready(compiled[name](*args, masses)))
        if name not in MAPPING_VARIANTS:
            errors[name] = relative_error(values[name][:reference_loads], reference)
    progress(f"alternating forward runs on {jax.device_count()} device(s) ...")
    cpu = {}
    runs = alternating_runs({n: (compiled[n], implementations[n][1] + (masses,)) for n in compiled}, repeats, cpu)
    objective, naive_objective = values["hpsjax"], values["naive_jax"]
    run_s = min(runs["hpsjax"])
    out.update(
        jax_compile_s=compile_s["hpsjax"],
        jax_batch_run_s=run_s,
        jax_batch_runs_s=runs["hpsjax"],
        jax_steps_per_s=batch * steps / run_s,
        naive_compile_s=compile_s["naive_jax"],
        naive_batch_run_s=min(runs["naive_jax"]),
        naive_batch_runs_s=runs["naive_jax"],
        naive_steps_per_s=batch * steps / min(runs["naive_jax"]),
        naive_device_count=len(masses.sharding.device_set),
        forward_over_naive_throughput=min(runs["naive_jax"]) / run_s,
        forward_over_naive_pairwise_median=statistics.median(n / h for n, h in zip(runs["naive_jax"], runs["hpsjax"])),
        jax_batch_cpu_s=min(cpu["hpsjax"]),
        naive_batch_cpu_s=min(cpu["naive_jax"]),
        forward_over_naive_cpu_time=min(cpu["naive_jax"]) / min(cpu["hpsjax"]),
        forward_load_average_1min=os.getloadavg()[0],
        forward_chunk=case.chunk,
    )
    if "hpsjax_unchunked" in compiled:
        out.update(
            # each load computed by the same code whatever the mapping: equal to rounding (XLA compiles a
            # chunk-sized program, whose vectorisation may differ in the last bit)
            chunked_vs_unchunked_max_relative_difference=max(
                float(np.max(np.abs(values[a] / values[b] - 1.0)))
                for a, b in (("hpsjax", "hpsjax_unchunked"), ("naive_jax_chunked", "naive_jax"))
            ),
            jax_unchunked_batch_run_s=min(runs["hpsjax_unchunked"]),
            naive_chunked_batch_run_s=min(runs["naive_jax_chunked"]),
            chunked_over_unchunked_hpsjax=min(runs["hpsjax_unchunked"]) / run_s,
            chunked_over_unchunked_naive=min(runs["naive_jax"]) / min(runs["naive_jax_chunked"]),
            forward_over_naive_throughput_both_chunked=min(runs["naive_jax_chunked"]) / run_s,
            forward_over_naive_throughput_both_unchunked=min(runs["naive_jax"]) / min(runs["hpsjax_unchunked"]),
        )
    if "diffrax_rk4" in compiled:
        out.update(
            diffrax_compile_s=compile_s["diffrax_rk4"],
            diffrax_batch_run_s=min(runs["diffrax_rk4"]),
            diffrax_batch_runs_s=runs["diffrax_rk4"],
            diffrax_steps_per_s=batch * steps / min(runs["diffrax_rk4"]),
            forward_over_diffrax_throughput=min(runs["diffrax_rk4"]) / run_s,
            forward_over_diffrax_cpu_time=min(cpu["diffrax_rk4"]) / min(cpu["hpsjax"]),
            diffrax_vs_hpsjax_relative_difference=float(np.max(np.abs(values["diffrax_rk4"] / values["hpsjax"] - 1.0))),
        )
    if jax.device_count() > 1:
        progress("the same on one device, alternating ...")
        one = {
            name: (jax.jit(fn).lower(*args, one_device).compile(), args + (one_device,))
            for name, (fn, args) in implementations_of(dataclasses.replace(case, devices=1)).items()
        }
        for function, args in one.values():
            jax.block_until_ready(function(*args))
        cpu1 = {}
        runs1 = alternating_runs(one, repeats, cpu1)
        out.update(
            jax_batch_run_s_one_device=min(runs1["hpsjax"]),
            jax_steps_per_s_one_device=batch * steps / min(runs1["hpsjax"]),
            naive_batch_run_s_one_device=min(runs1["naive_jax"]),
            forward_over_naive_throughput_one_device=min(runs1["naive_jax"]) / min(runs1["hpsjax"]),
            forward_over_naive_cpu_time_one_device=min(cpu1["naive_jax"]) / min(cpu1["hpsjax"]),
            forward_one_device_load_average_1min=os.getloadavg()[0],
        )
        if "hpsjax_unchunked" in runs1:
            out.update(
                jax_unchunked_batch_run_s_one_device=min(runs1["hpsjax_unchunked"]),
                naive_chunked_batch_run_s_one_device=min(runs1["naive_jax_chunked"]),
                forward_over_naive_throughput_both_chunked_one_device=min(runs1["naive_jax_chunked"])
                / min(runs1["hpsjax"]),
                forward_over_naive_throughput_both_unchunked_one_device=min(runs1["naive_jax"])
                / min(runs1["hpsjax_unchunked"]),
            )
        if "diffrax_rk4" in runs1:
            out["forward_over_diffrax_throughput_one_device"] = min(runs1["diffrax_rk4"]) / min(runs1["hpsjax"])

    progress("hpsjax gradient (forward mode, in a child process) ...")
    child = measure_in_child("forward", batch, steps, repeats)
    if "error" in child:
        raise RuntimeError(f"forward-mode gradient failed: {child['error']}")
    # the ratio from the child's alternating runs (same process, same minutes); the parent's forward time is
    # reported beside it
    out.update(
        grad_compile_s=child["compile_s"],
        grad_run_s=child["run_s"],
        grad_over_forward=child["run_s"] / child["forward_run_s"],
        grad_forward_run_s_same_process=child["forward_run_s"],
        grad_runs_s=child["gradient_runs_s"],
        grad_forward_runs_s=child["forward_runs_s"],
        grad_peak_memory_bytes=child["peak_rss_bytes"],
        gradient=child["gradient"],
        grad_mode="forward (jacfwd, 2 tangents)",
        grad_load_average_1min=child["load_average_1min"],
        grad_memory_detail={k: child[k] for k in ("rss_before_bytes", "xla_temp_bytes", "ru_maxrss_children_bytes")},
    )

    if reverse_batch:
        progress(
            f"hpsjax gradient (reverse mode, checkpoint={REVERSE_CHECKPOINT!r}, {reverse_batch} loads, "
            f"in a child process) ..."
        )
        child = measure_in_child("reverse", reverse_batch, steps, repeats)
        if "error" in child:
            out["reverse_grad_error"] = child["error"]
        else:
            out.update(
                reverse_grad_mode=f"reverse (jax.grad, simulate(..., checkpoint={REVERSE_CHECKPOINT!r}))",
                reverse_grad_batch=reverse_batch,
                reverse_grad_compile_s=child["compile_s"],
                reverse_grad_run_s=child["run_s"],
                reverse_grad_runs_s=child["gradient_runs_s"],
                reverse_grad_forward_run_s_same_process=child["forward_run_s"],
                reverse_grad_over_forward=child["run_s"] / child["forward_run_s"],
                reverse_grad_peak_memory_bytes=child["peak_rss_bytes"],
                reverse_grad_rss_before_bytes=child["rss_before_bytes"],
                reverse_grad_xla_temp_bytes=child["xla_temp_bytes"],
                reverse_gradient=child["gradient"],
                reverse_grad_load_average_1min=child["load_average_1min"],
            )
            if reverse_batch == batch:
                out["reverse_vs_forward_gradient_relative_difference"] = max(
                    abs(r / f - 1) for r, f in zip(child["gradient"], out["gradient"])
                )

    if grad16_batch:
        out.update(grad16_benchmark(grad16_batch, steps, repeats, progress))

    progress("SciPy solve_ivp ...")
    scipy_times, scipy_objective, nfev = [], [], 0
    for m in np.asarray(masses)[:scipy_loads]:
        start = time.perf_counter()
        acceleration, nfev = scipy_body_acceleration(case.road, float(m), steps, case.dt)
        scipy_times.append(time.perf_counter() - start)
        scipy_objective.append(float(metrics.wk_weighted_rms(jnp.asarray(acceleration), case.dt)))
    out.update(scipy_s_per_sim=statistics.median(scipy_times), scipy_rhs_evaluations=nfev)
    out["speedup_per_sim"] = out["scipy_s_per_sim"] / (run_s / batch)
    errors["scipy_rk45"] = relative_error(scipy_objective, reference)
    # the gradients compute the same objective (same steps): their values carry the forward run's error
    out["wk_relative_error"] = errors
    out["wk_reference"] = (
        f"hpsjax at dt/4 = {case.dt / 4:g} s (4 N RK4 steps on the same spline road), body "
        f"acceleration at t = k dt, first {min(batch, reference_loads)} loads (SciPy: load 0)"
    )

    if convergence_loads:
        progress(f"convergence: dt, dt/2, dt/4 against dt/8, {convergence_loads} loads ...")
        out.update(convergence(steps, convergence_loads))

    progress("reference nitrogen (reference-ee) beside BWR, alternating runs ...")
    out.update(reference_step_cost(case, masses, repeats=repeats))

    cost = rk4_step_cost(case, min(batch, 64))
    peak = (os.cpu_count() or 1) * nominal_clock_hz() * FLOP_PER_CYCLE_FLOAT64
    out.update(cost)
    out.update(
        peak_flops_per_s=peak,
        achieved_flops_per_s=cost["flops_per_step"] * batch * steps / run_s,
        achieved_bytes_per_s=cost["bytes_accessed_per_step"] * batch * steps / run_s,
        peak_assumption=f"{os.cpu_count()} cores x {nominal_clock_hz() / 1e9:.2f} GHz x "
        f"{FLOP_PER_CYCLE_FLOAT64} float64 flop/cycle (AVX-512, 2 FMA units)",
    )
    out["fraction_of_peak"] = out["achieved_flops_per_s"] / peak
    out.update(naive_step_cost(case, min(batch, 64)))
    out["naive_over_hpsjax_flops_per_step"] = out["naive_flops_per_step"] / out["flops_per_step"]
    out.update(forward_bound(steps, chunk=max(2, min(CHUNK, batch)), repeats=repeats, progress=progress))

    objective0 = float(objective[0])
    out["objective_load0"] = {
        "hpsjax": objective0,
        "naive_jax": float(naive_objective[0]),
        "scipy_rk45": scipy_objective[0],
        "reference_dt_over_4": float(reference[0]),
    }
    if "diffrax_rk4" in values:
        out["objective_load0"]["diffrax_rk4"] = float(values["diffrax_rk4"][0])
    out["relative_difference_load0"] = {
        "naive_vs_hpsjax": abs(float(naive_objective[0]) / objective0 - 1),
        "scipy_vs_hpsjax": abs(scipy_objective[0] / objective0 - 1),
    }
    out["mean_objective"] = float(jnp.mean(objective))
    out["load_average_1min_end"] = os.getloadavg()[0]
    out["targets"] = {
        "time_per_sim_at_most_scipy_over_3000": out["speedup_per_sim"] >= 3000,
        "forward_at_least_3x_naive_same_devices": out["forward_over_naive_throughput"] >= 3,
        "forward_at_least_3x_naive_same_devices_cpu_time": out["forward_over_naive_cpu_time"] >= 3,
        "gradient_at_most_4x_forward": out["grad_over_forward"] <= 4,
        "gradient_peak_memory_at_most_2GiB": (out["grad_peak_memory_bytes"] or np.inf) <= 2**31,
        "gradient_compile_at_most_10s": out["grad_compile_s"] <= 10,
        "reverse_gradient_at_most_5x_forward": out.get("reverse_grad_over_forward", np.inf) <= 5,
        "reverse_gradient_peak_memory_at_most_2GiB": out.get("reverse_grad_peak_memory_bytes", np.inf) <= 2**31,
        "wk_relative_error_at_most_1e-6": errors["hpsjax"] <= 1e-6,
        "wk_relative_error_of_every_method_at_most_1e-6": max(errors.values()) <= 1e-6,
    }
    return out


def plot(results: dict, directory: Path):
    fig, (ax,) = _common.figure(width=6.0, height=3.6)
    per_step = {
        "SciPy RK45\n(1 load)": results["steps"] / results["scipy_s_per_sim"],
        "naive JAX\n(batch)": results["naive_steps_per_s"],
        "hpsjax\n(batch)": results["jax_steps_per_s"],
        "hpsjax gradient\n(batch)": results["batch"] * results["steps"] / results["grad_run_s"],
    }
    bars = ax.bar(list(per_step), list(per_step.values()), color=["0.6", "0.45", "C0", "C1"])
    ax.set_yscale("log")
    ax.set_ylabel("simulated load-steps per second")
    ax.set_title(f"{results['batch']} loads x {results['steps']} steps, {results['cpu']}", fontsize=8)
    for bar, value in zip(bars, per_step.values()):
        ax.annotate(f"{value:.3g}", (bar.get_x() + bar.get_width() / 2, value), ha="center", va="bottom", fontsize=8)
    fig.tight_layout()
    return _common.save_figure(fig, directory, "benchmark")


def main(argv=None) -> int:
    p = _common.parser(__doc__.splitlines()[0])
    p.add_argument("--batch", type=int, default=None, help="number of loads (default 1024; 8 with --quick)")
    p.add_argument("--steps", type=int, default=None, help="RK4 steps of 1 ms (default 10000; 300 with --quick)")
    p.add_argument("--repeats", type=int, default=5, help="timed repeats after the warm-up (best; default 5)")
    p.add_argument(
        "--reverse-batch",
        type=int,
        default=None,
        help="loads for the checkpointed reverse-mode gradient (default: the batch; 0 skips it, the "
        "default with --quick)",
    )
    p.add_argument(
        "--devices",
        type=int,
        default=None,
        help="XLA host devices for the library's batch (default: one per core; read before JAX starts)",
    )
    p.add_argument(
        "--vector-width",
        type=int,
        default=0,
        choices=(0, 128, 256, 512),
        help="LLVM's preferred vector width in bits for every implementation (default 0: LLVM's own; 512 "
        "miscompiles jnp.arctan, used by the full vehicle's tyres, in jax 0.10.2; read before JAX starts)",
    )
    p.add_argument(
        "--grad16-batch",
        type=int,
        default=None,
        help="loads for the 16-variable gradients (default 128; 0 skips them, the default with --quick)",
    )
    p.add_argument(
        "--full-vehicle-batch",
        type=int,
        default=None,
        help="loads for the full vehicle against the quarter car (default 64; 0 skips it, the default with --quick)",
    )
    p.add_argument(
        "--grad16-only", action="store_true", help="run only the 16-variable gradients (--batch loads, --steps steps)"
    )
    p.add_argument(
        "--full-vehicle-only",
        action="store_true",
        help="run only the full vehicle against the quarter car (--batch loads, --steps steps)",
    )
    p.add_argument("--child-gradient", choices=GRADIENT_MODES, help=argparse_suppress())
    args = p.parse_args(argv)
    batch = (8 if args.quick else 1024) if args.batch is None else args.batch
    steps = (300 if args.quick else 10_000) if args.steps is None else args.steps
    if batch < 1 or steps < 10:
        raise _common.ExperimentError(f"--batch = {batch} must be >= 1 and --steps = {steps} >= 10")
    if args.repeats < 1:
        raise _common.ExperimentError(f"--repeats = {args.repeats} is outside the allowed range [1, inf)")
    for flag in ("reverse_batch", "grad16_batch", "full_vehicle_batch"):
        value = getattr(args, flag)
        if value is not None and value < 0:
            raise _common.ExperimentError(
                f"--{flag.replace('_', '-')} = {value} (loads) is outside the allowed range [0, inf) (0 skips it)"
            )
    if args.child_gradient:
        print(json.dumps(_child_gradient(args.child_gradient, batch, steps, args.repeats)))
        return 0
    _common.check_outputs(args)
    progress = functools.partial(print, file=sys.stderr, flush=True)
    if args.grad16_only:
        _common.write_json(args.json, grad16_benchmark(batch, steps, 1 if args.quick else args.repeats, progress))
        return 0
    if args.full_vehicle_only:
        _common.write_json(args.json, full_vehicle_speed(batch, steps, 1 if args.quick else args.repeats, progress))
        return 0
    results = run_benchmark(
        batch,
        steps,
        repeats=1 if args.quick else args.repeats,
        reverse_batch=((0 if args.quick else None) if args.reverse_batch is None else args.reverse_batch),
        grad16_batch=((0 if args.quick else 128) if args.grad16_batch is None else args.grad16_batch),
        convergence_loads=2 if args.quick else 8,
        progress=progress,
    )
    full_batch = (0 if args.quick else 64) if args.full_vehicle_batch is None else args.full_vehicle_batch
    if full_batch:
        results.update(full_vehicle_speed(full_batch, steps, 1 if args.quick else args.repeats, progress))
        results["targets"].update(
            full_vehicle_step_at_most_5x_quarter_car_step=results["full_vehicle_step_over_quarter_car_step"] <= 5,
            full_vehicle_grad_compile_at_most_15s=results["full_vehicle_grad_compile_s"] <= 15,
        )
    if args.plot is not None:
        plot(results, args.plot)
    _common.write_json(args.json, results)
    return 0


def argparse_suppress():
    import argparse

    return argparse.SUPPRESS


if __name__ == "__main__":
    sys.exit(_common.run(main))
