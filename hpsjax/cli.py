"""The `hpsjax` command line.

Errors in the user's input end the command with one readable line on stderr and exit status 2; no output file is
left behind, and existing outputs are left as they were. Warnings (a run that left the gas models' validated
envelope) are printed as `hpsjax simulate: warning: ...` lines and stored in the JSON's `warnings`.

Signals: Ctrl-C (SIGINT) ends the command at once with one line and exit status 130, SIGTERM with exit status 143;
temporary files being written are removed first and no output is replaced half-way. The simulation runs in a
worker thread so that the main thread answers a signal even while XLA compiles or runs.

Exit statuses: 0 success, 2 bad input (or a run that failed because of it), 130 interrupted, 143 terminated.
"""

from __future__ import annotations

import argparse
import functools
import os
import signal
import sys
import threading
from typing import Any

import hpsjax

EXIT_INPUT = 2
EXIT_INTERRUPTED = 128 + signal.SIGINT  # 130
EXIT_TERMINATED = 128 + signal.SIGTERM  # 143


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line instead of usage + message
        self.exit(EXIT_INPUT, f"{self.prog}: error: {message}\n")


def _enable_x64() -> None:
    import jax

    jax.config.update("jax_enable_x64", True)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="hpsjax", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"hpsjax {hpsjax.__version__}")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser)
    sim = sub.add_parser("simulate", help="simulate a vehicle described by a TOML config")
    sim.add_argument("config", help="TOML configuration (SI units; see docs/reference/configuration.md)")
    sim.add_argument(
        "--json",
        help="write the metrics, units, warnings and resolved config to this JSON file "
        "(without it the metrics are printed as a table)",
    )
    sim.add_argument("--plot", help="write a PNG figure of the response to this file")
    sim.add_argument(
        "--design",
        metavar="DESIGN.json",
        help="take the [strut] table from this design JSON (of hpsjax optimise --json, or "
        "optimise/design_4s4.py --json) instead of the configuration's",
    )
    opt = sub.add_parser("optimise", help="optimise a strut design described by a TOML config with a [design] table")
    opt.add_argument("config", help="TOML configuration with a [design] table (see docs/guide/design.md)")
    opt.add_argument("--json", help="write the design result (optimum, metrics, units, strut table, warnings)")
    opt.add_argument("--plot", metavar="DIR", help="write the figures (PNG) into this folder")
    return parser


def _stop(code: int, message: str) -> None:
    """Leave now from a signal handler: remove temporaries, one line on stderr, exit status `code`."""
    from hpsjax._files import remove_temporaries

    remove_temporaries()
    try:
        sys.stderr.write(f"hpsjax: {message}\n")
        sys.stderr.flush()
    finally:
        os._exit(code)  # the worker thread may be inside XLA: do not wait for it


def _install_signal_handlers() -> dict:
    """Handlers that stop at once and clean up; returns the previous ones (restored by `main`)."""
    previous = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    signal.signal(signal.SIGINT, lambda *_: _stop(EXIT_INTERRUPTED, "interrupted (Ctrl-C); no output written"))
    signal.signal(signal.SIGTERM, lambda *_: _stop(EXIT_TERMINATED, "terminated (SIGTERM); no output written"))
    return previous


def _in_worker(function, *args: Any) -> Any:
    """`function(*args)` in a daemon thread, the main thread waiting for it (so that it can take signals)."""
    result: dict[str, Any] = {}

    def target() -> None:
        try:
            result["value"] = function(*args)
        except BaseException as error:  # handed to the main thread
            result["error"] = error

    worker = threading.Thread(target=target, name="hpsjax-simulate", daemon=True)
    worker.start()
    while worker.is_alive():
        worker.join(0.2)
    if "error" in result:
        raise result["error"]
    return result["value"]


def _check_plotting(args: argparse.Namespace) -> None:
    """Refuse `--plot` before the run when matplotlib (the `plot` extra) is missing."""
    from hpsjax.config import ConfigError
    from hpsjax.plot import PLOT_EXTRA, matplotlib_available

    if args.plot is not None and not matplotlib_available():
        raise ConfigError(f"--plot {args.plot}: {PLOT_EXTRA}")


def _simulate(args: argparse.Namespace) -> int:
    from hpsjax.config import ConfigError, load_config, run
    from hpsjax.config.errors import cut
    from hpsjax.config.runner import (
        check_not_inputs,
        make_payload,
        metrics_table,
        output_target,
        road_file,
        run_warnings,
        same_file,
        write_outputs,
    )

    def compute():
        strut = None
        if args.design is not None:
            from hpsjax.design import read_design_strut

            where = f"--design: design file {cut(args.design)}"
            if "\0" in args.design:
                raise ConfigError("--design: a file name cannot contain a NUL character")
            try:
                strut = read_design_strut(args.design)
            except UnicodeDecodeError as error:
                raise ConfigError(
                    f"{where}: not UTF-8 text (byte {error.object[error.start]:#04x} at offset {error.start})"
                ) from None
            except RecursionError:
                raise ConfigError(f"{where}: cannot be read as JSON (nested too deeply)") from None
            except ValueError as error:
                raise ConfigError(f"--design: {error}") from None
        spec = load_config(args.config, strut=strut)
        check_not_inputs(outputs, {"road profile file ([road] path)": road_file(spec)})
        trajectory, metrics = run(spec)
        return spec, trajectory, metrics, run_warnings(spec, metrics, trajectory)

    try:
        json_path = None if args.json is None else output_target("--json", args.json)
        plot_path = None if args.plot is None else output_target("--plot", args.plot)
        _check_plotting(args)
        if json_path is not None and plot_path is not None and same_file(json_path, plot_path):
            raise ConfigError(f"--json and --plot name the same file {args.json!r}: give two files")
        outputs = {"--json": json_path, "--plot": plot_path}
        check_not_inputs(outputs, {"configuration file": args.config, "--design file": args.design})
        spec, trajectory, metrics, warnings = _in_worker(compute)
        payload = make_payload(spec, metrics, warnings, trajectory)
        write_outputs(spec, trajectory, payload, json_path=json_path, plot_path=plot_path)
    except ConfigError as error:
        print(f"hpsjax simulate: error: {error}", file=sys.stderr)
        return EXIT_INPUT
    except RecursionError:
        print("hpsjax simulate: error: the configuration is nested too deeply", file=sys.stderr)
        return EXIT_INPUT
    for warning in warnings:
        print(f"hpsjax simulate: warning: {warning}", file=sys.stderr)
    if json_path is None:
        print(metrics_table(metrics))
    return 0


# the figures `hpsjax optimise --plot DIR` writes into DIR (those that apply to the study)
OPTIMISE_FIGURES = ("time_histories.png", "landscape.png", "loads.png")


def _save_png(fig, temporary) -> None:
    fig.savefig(temporary, format="png", dpi=110, bbox_inches="tight")


def _optimise(args: argparse.Namespace) -> int:
    import numpy as np

    from hpsjax import design, plot
    from hpsjax._files import json_text, write_together
    from hpsjax.config import ConfigError
    from hpsjax.config.design import load_design
    from hpsjax.config.errors import cut
    from hpsjax.config.runner import check_not_inputs, output_folder, output_target, road_file, same_file

    def compute():
        d = load_design(args.config)
        check_not_inputs(outputs, {"road profile file ([road] path)": road_file(d.run)})
        study, values = d.study, d.values
        summary, result = design.run_study(study, steps=values["steps"], grid=values["grid"] or None)
        reached = {**result.design, "objective": result.objective}
        bad = next(((k, float(v)) for k, v in reached.items() if not np.isfinite(v)), None)
        if bad is not None:  # a box with designs that cannot run (a gas used up, an unstable time step): no result
            raise ConfigError(
                f"[design] variables: the optimisation reached {bad[0]} = {bad[1]!r} (the simulation of a design "
                "in the box failed): narrow the bounds to designs that can run"
            )
        loads = None
        if d.loads is not None:
            masses = d.loads.sample(values["loads"], seed=values["load_seed"])
            sweep = design.load_sweep(study, result.design, masses, progress=True)
            loads = {
                "sprung_mass_kg": masses.tolist(),
                "metric": sweep["metric"].tolist(),
                "feasible": sweep["feasible"].tolist(),
                "mean": float(np.mean(sweep["metric"])),
                "p95": float(np.quantile(sweep["metric"], 0.95)),
                "feasible_fraction": float(np.mean(sweep["feasible"])),
                "warnings": design.load_warnings(study, result.design, masses),
            }
        return study, summary, result, loads

    try:
        json_path = None if args.json is None else output_target("--json", args.json)
        folder = None if args.plot is None else output_folder("--plot", args.plot)
        _check_plotting(args)
        figure_paths = {} if folder is None else {name: folder / name for name in OPTIMISE_FIGURES}
        if json_path is not None and folder is not None:
            clash = same_file(json_path, folder) or any(same_file(json_path, p) for p in figure_paths.values())
            if clash:
                raise ConfigError(
                    f"--json {cut(repr(args.json))} is the --plot folder or one of its figures "
                    f"({', '.join(OPTIMISE_FIGURES)}): give a JSON file outside them"
                )
        outputs = {"--json": json_path} | {f"--plot figure {name}": p for name, p in figure_paths.items()}
        check_not_inputs(outputs, {"configuration file": args.config})
        study, summary, result, loads = _in_worker(compute)
    except ConfigError as error:
        print(f"hpsjax optimise: error: {error}", file=sys.stderr)
        return EXIT_INPUT
    payload = design.result_json(result, loads=loads)
    payload["grid"] = summary["grid"]
    payload["strut_toml"] = design.strut_toml(result.strut)
    for warning in payload["warnings"]:
        print(f"hpsjax optimise: warning: {warning}", file=sys.stderr)
    width = max(len(k) for k in result.design)
    print(
        f"{study.metric_name} = {result.aux['metric']:.6g} {study.metric_unit} at the optimum "
        f"(penalised objective {result.objective:.6g}; {'feasible' if payload['feasible'] else 'INFEASIBLE'})"
    )
    for v in study.variables:
        print(f"  {v.key:<{width}} = {result.design[v.key]:.6g}   [{v.lower:g}, {v.upper:g}]")
    if loads is not None:
        print(
            f"over {len(loads['metric'])} loads: mean {loads['mean']:.4g}, p95 {loads['p95']:.4g} "
            f"{study.metric_unit}, {100 * loads['feasible_fraction']:.0f} % feasible"
        )
    if json_path is None:
        print(payload["strut_toml"])
    # the JSON and the figures are written together after the run, all of them or none (`write_together`)
    figures = {}
    if folder is not None:
        output = "body_position" if "roll" in study.metric_name else "body_acceleration"
        index = 1 if output == "body_position" else 0
        start = summary["start_design"]
        series = {
            label: np.asarray(study.simulate(x, outputs=(output,)).history[output])[index]
            for label, x in (("start (box centre)", start), ("optimum", result.design))
        }
        t = np.arange(study.excitation.n_steps) * study.dt
        figures[folder / "time_histories.png"] = plot.time_histories(
            t,
            series,
            "roll angle [rad]" if index else "body acceleration [m/s^2]",
            f"{study.name}: start and optimum",
        )
        if summary["grid"] is not None and len(study.variables) == 2:
            figures[folder / "landscape.png"] = plot.landscape(
                summary, study.name, paths={v.key: v.path for v in study.variables}
            )
        if loads is not None:
            figures[folder / "loads.png"] = plot.load_distributions(
                {study.metric_name: (loads["metric"], study.metric_unit)}
            )
    writers = {path: functools.partial(_save_png, fig) for path, fig in figures.items()}
    if json_path is not None:
        text = json_text(payload)
        writers[json_path] = lambda temporary: temporary.write_text(text, encoding="utf-8")
    try:
        write_together(writers)
    except OSError as error:
        print(f"hpsjax optimise: error: cannot write the output: {error}", file=sys.stderr)
        return EXIT_INPUT
    finally:
        for fig in figures.values():
            plot.pyplot().close(fig)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    _enable_x64()
    command = {"simulate": _simulate, "optimise": _optimise}.get(args.command)
    if command is not None:
        if threading.current_thread() is not threading.main_thread():
            return command(args)
        previous = _install_signal_handlers()
        try:
            return command(args)
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
