"""Thermal damping of a gas spring against excitation frequency (Els 2006, Fig. 2-11).

For each gas model (`ideal-ee`, `bwr-ee`) and amplitude X, the settled response to x = X sin(2 pi f t) is found by
shooting (`hpsjax.spring.periodic_response`) at log-spaced frequencies; from the settled cycle come the energy
dissipated per cycle (loop area, oint F dx) and the loss factor (tangent of the phase lag of the force's
fundamental behind the displacement). The small-amplitude curves are compared with the anelastic closed form
tan(delta) = (gamma - 1) omega tau/(1 + gamma omega^2 tau^2) and E = pi Im(K) X^2 (`hpsjax.spring`).

Setup (`_common`): 50 mm bore (A = 1.9635e-3 m^2), 0.4 L of gas at rest under 5886 N (3.1 MPa), tau = 6 s,
T_a = 293.15 K; amplitudes 1, 10 and 40 mm.

Usage: python experiments/thermal_damping.py [--json OUT] [--plot DIR] [--quick]
"""

from __future__ import annotations

import sys

import _common
import jax
import jax.numpy as jnp
import numpy as np

from hpsjax import spring as sp
from hpsjax.gas import GasModel

GAS_MODELS = ("ideal-ee", "bwr-ee")


def damping_curves(gas_model: str, amplitudes, frequencies, tau: float) -> dict:
    """Loss factor and energy per cycle on the (amplitude, frequency) grid for one gas model."""
    spring = sp.gas_spring_for_load(
        _common.STATIC_LOAD,
        piston_area=_common.PISTON_AREA,
        static_volume=_common.STATIC_VOLUME,
        gas=GasModel(gas_model, thermal_time_constant=tau),
    )
    n_steps = sp.steps_per_cycle(float(np.min(frequencies)), tau)
    X, f = np.meshgrid(np.asarray(amplitudes, float), np.asarray(frequencies, float), indexing="ij")

    def one(amplitude, frequency):
        r = sp.periodic_response(spring, amplitude, frequency, n_steps)
        return sp.loss_factor(r), sp.loop_energy(r), sp.cycle_heat(r)

    eta, energy, heat = jax.vmap(one)(jnp.asarray(X.ravel()), jnp.asarray(f.ravel()))
    gamma = float(sp.static_heat_capacity_ratio(spring))
    k_iso = float(sp.isothermal_rate(spring))
    stiffness = np.asarray(sp.anelastic_stiffness(k_iso, gamma, 2 * np.pi * f * tau))
    return {
        "spring": spring,
        "gamma": gamma,
        "isothermal_rate": k_iso,
        "loss_factor": np.asarray(eta).reshape(X.shape),
        "energy": np.asarray(energy).reshape(X.shape),
        "heat": np.asarray(heat).reshape(X.shape),
        "reference_loss_factor": np.asarray(sp.anelastic_loss_factor(gamma, 2 * np.pi * f * tau)),
        "reference_energy": np.pi * stiffness.imag * X**2,
    }


MAX_POINTS = 10_000  # frequencies of --points
MAX_TAU = 1e6  # s, --tau (as [strut] thermal_time_constant)


def frequency_grid(quick: bool, points: int = 41) -> tuple[np.ndarray, tuple[float, ...]]:
    """The run's excitation frequencies (Hz) and amplitudes (m): the full run spans 1e-4-10 Hz, from far below
    1/(2 pi tau) (isothermal) to far above it (adiabatic); `--quick` keeps four frequencies around the transition."""
    if quick:
        return np.logspace(-2.5, 1, 4), (1e-3, 40e-3)
    return np.logspace(-4, 1, points), (1e-3, 10e-3, 40e-3)


def main(argv=None) -> int:
    p = _common.parser(__doc__.splitlines()[0])
    p.add_argument(
        "--tau",
        type=_common.positive_float,
        default=_common.THERMAL_TIME_CONSTANT,
        help="thermal time constant in s (default 6, Els 1993)",
    )
    p.add_argument("--points", type=int, default=41, help="number of log-spaced frequencies (>= 3; default 41)")
    args = p.parse_args(argv)
    _common.check_outputs(args)
    if not 3 <= args.points <= MAX_POINTS:
        raise _common.ExperimentError(f"--points = {args.points} is outside the allowed range [3, {MAX_POINTS}]")
    if not args.tau <= MAX_TAU:  # the range of [strut] thermal_time_constant; beyond it the loss factor underflows
        raise _common.ExperimentError(f"--tau = {args.tau!r} s is outside the allowed range (0, {MAX_TAU:g}] s")
    frequencies, amplitudes = frequency_grid(args.quick, args.points)

    results = {name: damping_curves(name, amplitudes, frequencies, args.tau) for name in GAS_MODELS}
    curves = []
    for name, res in results.items():
        for i, amplitude in enumerate(amplitudes):
            curves.append(
                {
                    "gas_model": name,
                    "amplitude_m": float(amplitude),
                    "thermal_time_constant": float(args.tau),
                    "gamma": res["gamma"],
                    "frequency_hz": _common.as_list(frequencies),
                    "loss_factor": _common.as_list(res["loss_factor"][i]),
                    "energy_per_cycle_J": _common.as_list(res["energy"][i]),
                }
            )
            eta_err = np.max(np.abs(res["loss_factor"][i] / res["reference_loss_factor"][i] - 1))
            e_err = np.max(np.abs(res["energy"][i] / res["reference_energy"][i] - 1))
            law = np.max(np.abs(res["heat"][i] / res["energy"][i] + 1))
            sys.stderr.write(
                f"{name:9s} X = {1e3 * amplitude:4.0f} mm  gamma = {res['gamma']:.4f}  "
                f"max|eta/eta_anelastic - 1| = {eta_err:.2e}  max|E/E_anelastic - 1| = {e_err:.2e}  "
                f"max|oint Q dt / oint F dx + 1| = {law:.1e}  peak eta = {res['loss_factor'][i].max():.4f} "
                f"at {frequencies[np.argmax(res['loss_factor'][i])]:.4f} Hz\n"
            )
    _common.write_json(args.json, {"thermal_time_constant": float(args.tau), "curves": curves})

    if args.plot is not None:
        fig, (ax_e, ax_eta) = _common.figure(ncols=2)
        styles = {"ideal-ee": "--", "bwr-ee": "-"}
        for name, res in results.items():
            for i, amplitude in enumerate(amplitudes):
                label = f"{name}, X = {1e3 * amplitude:.0f} mm"
                ax_e.loglog(frequencies, res["energy"][i], styles[name], label=label)
                ax_eta.semilogx(frequencies, res["loss_factor"][i], styles[name], label=label)
        for name, marker in (("ideal-ee", "o"), ("bwr-ee", "x")):
            res = results[name]
            ax_eta.semilogx(
                frequencies,
                res["reference_loss_factor"][0],
                marker,
                ms=3,
                mfc="none",
                color="k",
                label=f"anelastic closed form, gamma = {res['gamma']:.3f}",
            )
        ax_e.set(
            xlabel="frequency (Hz)",
            ylabel="energy dissipated per cycle (J)",
            title="Thermal damping (cf. Els 2006, Fig. 2-11)",
        )
        ax_eta.set(xlabel="frequency (Hz)", ylabel="loss factor tan(delta)", title=f"tau = {args.tau:g} s")
        ax_e.legend(fontsize=6)
        ax_eta.legend(fontsize=6)
        for ax in (ax_e, ax_eta):
            ax.grid(True, which="both", lw=0.3)
        fig.tight_layout()
        _common.save_figure(fig, args.plot, "thermal_damping")
    return 0


if __name__ == "__main__":
    sys.exit(_common.run(main))
