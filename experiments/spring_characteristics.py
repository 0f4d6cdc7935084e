"""Isothermal and adiabatic gas-spring characteristics and the static spring rate (Els 2006, Fig. 2-7, Eq. 2-2).

Left: strut force against compression for the isothermal and the reversible adiabatic process, ideal gas and BWR
(`hpsjax.spring.isothermal_force`, `adiabatic_force`). Right: the static (tangent) rate at x = 0 against the
static pressure, at the same static gas volume, beside Meller's c = n p A^2/V with n = 1.35 (and n = 1, gamma).

Setup (`_common`): 50 mm bore, 0.4 L of gas at rest under 5886 N (3.1 MPa), T_a = 293.15 K; compression
-100 to +100 mm; static pressures 1-20 MPa for the rate.

Usage: python experiments/spring_characteristics.py [--json OUT] [--plot DIR] [--quick]
"""

from __future__ import annotations

import sys

import _common
import jax
import numpy as np

from hpsjax import spring as sp
from hpsjax.gas import GasModel, ideal_gamma, polytropic_spring_rate

MELLER_EXPONENT = 1.35
PROCESSES = {"isothermal": sp.isothermal_force, "adiabatic": sp.adiabatic_force}
EQUATIONS_OF_STATE = {"ideal": "ideal-ee", "bwr": "bwr-ee"}  # the gas model supplies the equation of state


def characteristics(displacement, static_pressures):
    base = sp.gas_spring_for_load(
        _common.STATIC_LOAD, piston_area=_common.PISTON_AREA, static_volume=_common.STATIC_VOLUME
    )
    curves, rates, static = [], [], {}
    for eos, model in EQUATIONS_OF_STATE.items():
        spring = base.replace(gas=GasModel(model))
        for process, force in PROCESSES.items():
            curves.append(
                {"equation_of_state": eos, "process": process, "force_N": _common.as_list(force(spring, displacement))}
            )
            rate = jax.vmap(lambda p, f=force, s=spring: sp.tangent_stiffness(f, s.replace(static_pressure=p)))(
                static_pressures
            )
            meller = np.asarray(
                jax.vmap(lambda p, s=spring: sp.meller_rate(s.replace(static_pressure=p), MELLER_EXPONENT))(
                    static_pressures
                )
            )
            rates.append(
                {
                    "equation_of_state": eos,
                    "process": process,
                    "static_rate_N_per_m": _common.as_list(rate),
                    "ratio_to_meller_1_35": _common.as_list(np.asarray(rate) / meller),
                }
            )
            k = float(sp.tangent_stiffness(force, spring))
            static[f"{eos}_{process}"] = {
                "static_rate_N_per_m": k,
                "ratio_to_meller_1_35": k / float(sp.meller_rate(spring, MELLER_EXPONENT)),
            }
    return base, curves, rates, static


def main(argv=None) -> int:
    p = _common.parser(__doc__.splitlines()[0])
    args = p.parse_args(argv)
    _common.check_outputs(args)
    n = 21 if args.quick else 201
    displacement = np.linspace(-0.1, 0.1, n)
    static_pressures = np.linspace(1e6, 20e6, 5 if args.quick else 39)
    base, curves, rates, static = characteristics(displacement, static_pressures)
    gamma = float(ideal_gamma(base.gas.ambient_temperature))
    data = {
        "piston_area_m2": base.piston_area,
        "static_volume_m3": base.static_volume,
        "static_pressure_Pa": float(base.static_pressure),
        "ambient_temperature_K": base.gas.ambient_temperature,
        "ideal_gamma": gamma,
        "meller_exponent": MELLER_EXPONENT,
        "meller_rate_N_per_m": float(sp.meller_rate(base, MELLER_EXPONENT)),
        "static": static,
        "displacement_m": _common.as_list(displacement),
        "curves": curves,
        "rate_static_pressure_Pa": _common.as_list(static_pressures),
        "rates": rates,
    }
    for key, value in static.items():
        sys.stderr.write(
            f"{key:16s} static rate {value['static_rate_N_per_m']:9.0f} N/m = "
            f"{value['ratio_to_meller_1_35']:.4f} x Meller (n = 1.35)\n"
        )
    _common.write_json(args.json, data)

    if args.plot is not None:
        fig, (ax_f, ax_k) = _common.figure(ncols=2)
        styles = {"isothermal": "-", "adiabatic": "--"}
        colours = {"ideal": "C0", "bwr": "C3"}
        for c in curves:
            ax_f.plot(
                1e3 * displacement,
                1e-3 * np.asarray(c["force_N"]),
                styles[c["process"]],
                color=colours[c["equation_of_state"]],
                label=f"{c['equation_of_state']}, {c['process']}",
            )
        for r in rates:
            ax_k.plot(
                1e-6 * static_pressures,
                1e-3 * np.asarray(r["static_rate_N_per_m"]),
                styles[r["process"]],
                color=colours[r["equation_of_state"]],
                label=f"{r['equation_of_state']}, {r['process']}",
            )
        meller = polytropic_spring_rate(MELLER_EXPONENT, static_pressures, base.static_volume, base.piston_area)
        ax_k.plot(1e-6 * static_pressures, 1e-3 * meller, ":", color="k", label="Meller, n = 1.35")
        ax_f.axvline(0, color="0.6", lw=0.5)
        ax_f.set(
            xlabel="compression x (mm)",
            ylabel="strut force (kN)",
            title=f"Gas spring, P_s = {1e-6 * base.static_pressure:.1f} MPa, V_s = {1e3 * base.static_volume:g} L",
        )
        ax_k.set(
            xlabel="static pressure (MPa)",
            ylabel="static rate (kN/m)",
            title="Static rate vs Meller c = n p A^2/V (cf. Els Fig. 2-7)",
        )
        for ax in (ax_f, ax_k):
            ax.grid(True, lw=0.3)
            ax.legend(fontsize=7)
        fig.tight_layout()
        _common.save_figure(fig, args.plot, "spring_characteristics")
    return 0


if __name__ == "__main__":
    sys.exit(_common.run(main))
