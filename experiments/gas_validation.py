"""Validation of the BWR nitrogen model against CoolProp's reference EOS (Span et al. 2000).

Maximum relative errors of pressure and c_v on a 21 x 40 grid over 250-450 K and 1-40 MPa (states from CoolProp),
for both published BWR constant sets: the numbers in the README's validation table. Needs CoolProp (test extra).

    python experiments/gas_validation.py [--json OUT]
"""

from __future__ import annotations

import numpy as np

import _common  # enables float64
from hpsjax import gas


def run(n_temperatures: int = 21, n_pressures: int = 40) -> dict:
    try:
        import CoolProp.CoolProp as CP
    except ImportError:
        raise _common.ExperimentError("CoolProp is needed: pip install -e '.[test]'") from None
    T = np.linspace(250.0, 450.0, n_temperatures)
    P = np.linspace(1e6, 40e6, n_pressures)
    TT, PP = np.meshgrid(T, P, indexing="ij")
    v = np.vectorize(lambda t, p: 1.0 / CP.PropsSI("Dmass", "T", t, "P", p, "Nitrogen"))(TT, PP)
    cv = np.vectorize(lambda t, p: CP.PropsSI("Cvmass", "T", t, "P", p, "Nitrogen"))(TT, PP)
    out = {"grid": {"temperature_K": [T[0], T[-1], n_temperatures], "pressure_Pa": [P[0], P[-1], n_pressures]},
           "sets": {}}
    for name, k in [("handbook", gas.BWR_HANDBOOK), ("cooper_goldfrank", gas.BWR_COOPER_GOLDFRANK)]:
        p_err = np.abs(np.asarray(gas.bwr_pressure(TT, v, k)) / PP - 1)
        cv_err = np.abs(np.asarray(gas.bwr_cv(TT, v, k)) / cv - 1)
        worst = np.unravel_index(np.argmax(p_err), p_err.shape)
        out["sets"][name] = {
            "source": k.source,
            "max_pressure_error": float(p_err.max()),
            "worst_pressure_state": {"T_K": float(TT[worst]), "P_Pa": float(PP[worst])},
            "max_cv_error_up_to_20MPa": float(cv_err[PP <= 20e6].max()),
            "max_cv_error_up_to_40MPa": float(cv_err.max()),
            "ideal_gas_max_pressure_error": float(np.abs(gas.GAS_CONSTANT * TT / v / PP - 1).max()),
        }
    out["default"] = "handbook" if gas.DEFAULT_BWR is gas.BWR_HANDBOOK else "cooper_goldfrank"
    return out


def main(argv=None) -> int:
    args = _common.parser(__doc__.splitlines()[0]).parse_args(argv)
    _common.check_outputs(args)
    result = run(11, 20) if args.quick else run()
    for name, r in result["sets"].items():
        print(f"{name:17s} P {100 * r['max_pressure_error']:.2f} %  c_v<=20 MPa "
              f"{100 * r['max_cv_error_up_to_20MPa']:.2f} %  c_v<=40 MPa {100 * r['max_cv_error_up_to_40MPa']:.2f} %"
              f"  (ideal gas P {100 * r['ideal_gas_max_pressure_error']:.1f} %)")
    if args.json:
        _common.write_json(args.json, result)
    return 0


if __name__ == "__main__":
    raise SystemExit(_common.run(main))
