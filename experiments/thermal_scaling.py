"""Effect of a size-dependent thermal time constant on the ride optimum (issue 11, item 6).

The ride study (`hpsjax.design.ride_study`: quarter car on the Belgian-paving proxy, valve 3 and the bypass valves
open, accumulator 2 volume and damper 2 designed) is optimised with L-BFGS three times: with the sources' fixed
tau = 6 s in both accumulators (Els 1993), and with tau_i = 6 s (V_i/V_ref)^(1/3)
(`Strut.thermal_time_constant_reference_volume`) for two reference volumes that bracket the unknown size of the
accumulators on which Els measured 6 s. Each optimum is also evaluated under the other models.

    python experiments/thermal_scaling.py [--quick] [--json OUT]

`--quick`: 6 s of paving at dt = 1 ms and 15 L-BFGS steps from the centre of the box (the design study's quick
settings); otherwise 10 s and 40 steps. Accumulator 1 and damper 1 are held at `HANDLING_DESIGN`.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import jax

from hpsjax import _scripts as scripts
from hpsjax import design
from hpsjax._files import atomic_write_text, json_text
from hpsjax.gas import GasModel
from hpsjax.strut import Strut

HANDLING_DESIGN = {"accumulator_1_volume": 0.15e-3, "damper_1_coefficient": 15000.0}  # m^3, N s/m
REFERENCE_VOLUMES = (None, 0.15e-3, 1.0e-3)  # m^3; None: tau fixed at 6 s


def study_with(reference_volume, quick: bool):
    """The ride study on the default strut (levelled, `bwr-ee`) with the given reference volume (m^3 or None)."""
    strut = Strut(gas=GasModel("bwr-ee"), levelling=True, thermal_time_constant_reference_volume=reference_volume)
    return design.ride_study(HANDLING_DESIGN, strut=strut, duration=6.0 if quick else 10.0)


def main(argv=None) -> int:
    jax.config.update("jax_enable_x64", True)  # entry point: float64, as the design scripts
    parser = scripts.parser(__doc__.splitlines()[0], common=False)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--json", metavar="OUT")
    args = parser.parse_args(argv)
    scripts.check_outputs(argparse.Namespace(json=None if args.json is None else Path(args.json)))
    t0 = time.perf_counter()
    studies = {ref: study_with(ref, args.quick) for ref in REFERENCE_VOLUMES}
    rows = []
    for ref, study in studies.items():
        result = design.optimise(study, None, steps=15 if args.quick else 40, warn=False)
        cross = {str(other): float(jax.jit(s.objective)(result.design)) for other, s in studies.items()}
        taus = study.apply(result.design).thermal_time_constants()
        rows.append(
            {
                "reference_volume_m3": ref,
                "accumulator_2_volume_m3": result.design["accumulator_2_volume"],
                "damper_2_coefficient_N_s_per_m": result.design["damper_2_coefficient"],
                "objective": result.objective,
                "wk_rms_m_s2": float(result.aux["metric"]),
                "feasible": bool(result.aux["feasible"]),
                "thermal_time_constants_s": [float(t) for t in taus],
                "objective_under_each_model": cross,
                "evaluations": result.evaluations,
            }
        )
    out = {
        "handling_design": HANDLING_DESIGN,
        "quick": args.quick,
        "rows": rows,
        "wall_time_s": time.perf_counter() - t0,
    }
    print(
        "| tau model | V2 [L] | c2 [kN s/m] | J | Wk RMS [m/s^2] | tau_1, tau_2 [s] | J of this design under "
        "fixed / V_ref 0.15 L / V_ref 1 L |"
    )
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        label = (
            "fixed 6 s" if r["reference_volume_m3"] is None else f"6 s at V_ref = {r['reference_volume_m3'] * 1e3:g} L"
        )
        cross = " / ".join(f"{v:.5g}" for v in r["objective_under_each_model"].values())
        print(
            f"| {label} | {r['accumulator_2_volume_m3'] * 1e3:.4g} | {r['damper_2_coefficient_N_s_per_m'] / 1e3:.4g} "
            f"| {r['objective']:.5g} | {r['wk_rms_m_s2']:.5g} | "
            f"{r['thermal_time_constants_s'][0]:.3g}, {r['thermal_time_constants_s'][1]:.3g} | {cross} |"
        )
    print(f"wall time {out['wall_time_s']:.0f} s")
    if args.json:
        atomic_write_text(args.json, json_text(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(scripts.run(main))
