"""Command line:

    python -m orchestrator run SCENARIO [--out DIR] [--set key=value ...] [--jobs N] [--quiet]
                               [--scheduler tcp://HOST:PORT] [--store DIR] [--restart]
    python -m orchestrator fig92 DIR [DIR ...] [--out FILE]
    python -m orchestrator design --law LAW --q1 Q1 --q2 Q2 [--rho R] [--V V] [--road ROAD] [--alpha A]
                                  [--mb KG] [--mw KG] [--kt N/m] [--into SCENARIO --system NAME]
    python -m orchestrator design-half-car --q-tyre Q --q-suspension Q [--car active|semi_active]
                                  [--road uncorrelated|pade|exact] [--pade KIND-N] [--q-body Q] [--rho R]
                                  [--hold-front-on-rear] [--minus-spring] [--into SCENARIO --system NAME]
    python -m orchestrator identify-road MEASUREMENTS.csv --speed V [--vehicle KEY=VALUE ...] [--band LO HI]
                                  [--fit G,p[,Ct,Mb...]] [--arm-position R] [--out DIR] [--write-scenario PATH]
    python -m orchestrator identify-road --rms VALUES.toml [--vehicle KEY=VALUE ...] [--fit ...] [--out DIR]

Exit status: 0 done, 1 an FMU failed (SimulationError) or a design has no
stabilising optimum (NoSolutionError), 2 a user mistake (ConfigError or bad
arguments), 3 the system refused a write (EnvironmentFault: full disk,
read-only folder, no permission), 130 interrupted. Errors are one line on
stderr, no traceback; `python -m orchestrator --debug COMMAND ...` raises them
instead, with their traceback.

This module parses arguments, calls the layer that does the work and prints what
it returns. Each command imports its modules inside its function, deliberately:
`--help`, an argument error and `import orchestrator.cli` then load no numpy,
scipy, pandas, fmpy or matplotlib (tests/test_layers.py checks it).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from orchestrator.control.laws import DESIGN_ROADS
from orchestrator.errors import ConfigError, EnvironmentFault, NoSolutionError, SimulationError


class _Parser(argparse.ArgumentParser):
    """argparse with its errors as one line, like every other mistake."""

    def error(self, message):
        self.exit(2, f"error: {self.prog}: {message} (see {self.prog} --help)\n")


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="python -m orchestrator", description="Co-simulation studies of vehicle suspensions.")
    parser.add_argument("--debug", action="store_true",
                        help="show the traceback of an error instead of its one line")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    run = commands.add_parser("run", help="run a scenario and write its results",
                              description="Simulate every system of a scenario and write metrics.csv, "
                                          "report.md and plots.")
    run.add_argument("scenario", type=Path, metavar="SCENARIO", help="scenario file (TOML), e.g. scenarios/ch3.toml")
    run.add_argument("--out", type=Path, metavar="DIR",
                     help="results folder, replaced whole once the new one is complete; only a results folder "
                          "this tool wrote is replaced (default: results/<scenario name>)")
    run.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                     help="override a scenario key, e.g. --set simulation.duration=20.48 or "
                          "--set systems.passive.parameters.Cs=2000 (repeatable)")
    run.add_argument("--jobs", type=int, default=os.cpu_count() or 1, metavar="N",
                     help="worker processes for the simulations (default: the number of CPUs, here "
                          f"{os.cpu_count() or 1}); 1 runs them in this process; the results do not depend on it")
    run.add_argument("--quiet", action="store_true", help="no progress output")
    run.add_argument("--scheduler", metavar="ADDRESS",
                     help="run the points of grid, list and contour sweeps on this dask.distributed scheduler, "
                          "e.g. tcp://127.0.0.1:8786 (default: the local process pool of --jobs)")
    run.add_argument("--store", type=Path, metavar="DIR",
                     help="folder of the sweeps' point stores (default: .sweeps/<out name>/ beside --out); a run "
                          "resumes from it when its settings match, so an interrupted sweep loses no point")
    run.add_argument("--restart", action="store_true",
                     help="discard the stored points of these settings and run every point again")

    fig92 = commands.add_parser(
        "fig92", help="draw the ACC-DTL charts of several results folders side by side (Fig 9.2)",
        description="Read each results folder's metrics.csv (its systems, as points) and curves.csv (its sweeps' "
                    "curves, if it has any) and draw one ACC-DTL panel per folder, e.g. "
                    "fig92 results/condA results/condB results/condC.")
    fig92.add_argument("folders", type=Path, nargs="+", metavar="DIR", help="results folder of a scenario run")
    fig92.add_argument("--out", type=Path, default=Path("results") / "fig92.png", metavar="FILE",
                       help="the PNG to write (default: results/fig92.png)")

    design = commands.add_parser(
        "design", help="design a chapter-4 active law and print its gains as JSON",
        description="Design an optimal active-suspension law for the quarter car (thesis chapter 4) minimising "
                    "J = E[q1 (x0 - x1)^2 + q2 (x1 - x2)^2 + rho u^2] (thesis units: m, kN; J at unit white-noise "
                    "intensity) and print it as JSON: the gains in thesis units (kN/m, kNs/m) named as the law "
                    "has them, and the StateFeedback FMU parameters in SI (N/m, N.s/m).")
    design.add_argument("--law", required=True, choices=tuple(DESIGN_ROADS),
                        help="limited: x1 - x2, x3, x4 (4.29), gradient search; thompson: Thompson's full-state "
                             "law (4.25), Riccati; suboptimal: Thompson's gains with x2 - x1 measured (4.26), J its own; "
                             "full: the five-gain full-state law (4.36), Riccati")
    design.add_argument("--q1", type=float, required=True, help="weight on the tyre deflection x0 - x1, > 0")
    design.add_argument("--q2", type=float, required=True, help="weight on the suspension deflection x1 - x2, > 0")
    design.add_argument("--rho", type=float, default=1.0, help="weight on the actuator force, > 0 (default 1)")
    design.add_argument("--V", type=float, default=20.0,
                        help="speed in m/s for the filtered white-noise road (default 20)")
    design.add_argument("--road", choices=("filtered", "integrated"),
                        help="design road: filtered white noise (eq 4.7) or integrated white noise (eq 4.5); "
                             "default: integrated for thompson and suboptimal, filtered otherwise")
    design.add_argument("--alpha", type=float, default=0.005,
                        help="filter coefficient in cycles/m of the filtered road (default 0.005)")
    design.add_argument("--mb", type=float, help="body mass in kg (SI; default Table 3.1's 317.5)")
    design.add_argument("--mw", type=float, help="wheel mass in kg (SI; default Table 3.1's 45.4)")
    design.add_argument("--kt", type=float, help="tyre stiffness in N/m (SI; default Table 3.1's 192000)")
    design.add_argument("--into", type=Path, metavar="SCENARIO",
                        help="write the StateFeedback parameters into this scenario file's system --system "
                             "(its controller_parameters line only) and check the scenario")
    design.add_argument("--system", metavar="NAME", help="the system of --into whose controller gets the gains")

    half = commands.add_parser(
        "design-half-car", help="design a chapter-7 half-car law (2x6 limited state) and print it as JSON",
        description="Design the limited-state law of the Table 7.1 half car (eqs 7.32-7.33) on filtered white "
                    "noise: uncorrelated front and rear roads (7.26), the rear the front through a Pade delay "
                    "(7.34-7.47), or the exact delay (frequency domain). Prints the gains (thesis units), the "
                    "index minimised and its gradient norm, the exact-delay index and the HalfCarLimitedState "
                    "parameters (SI).")
    half.add_argument("--car", choices=("active", "semi_active"), default="active",
                      help="active (7.15-7.17) or the continuously variable damper with its springs in the "
                           "design model (7.24-7.31); default active")
    half.add_argument("--road", choices=("uncorrelated", "pade", "exact"), default="uncorrelated",
                      help="design road (default uncorrelated)")
    half.add_argument("--pade", default="thesis-4", metavar="KIND-N",
                      help="delay approximation of --road pade: standard-1 ... standard-10 or thesis-4 (eq 7.37; "
                           "the default)")
    half.add_argument("--q-tyre", type=float, required=True, help="weight on front and rear tyre deflection, > 0")
    half.add_argument("--q-suspension", type=float, required=True,
                      help="weight on front and rear suspension deflection, > 0")
    half.add_argument("--q-body", type=float, default=0.0,
                      help="weight on front and rear body acceleration (--car semi_active only), >= 0")
    half.add_argument("--rho", type=float, default=1.0, help="weight on the force demands, > 0 (default 1)")
    half.add_argument("--V", type=float, default=20.0, help="speed in m/s (default 20): road filter and delay")
    half.add_argument("--alpha", type=float, default=0.005, help="road filter coefficient in cycles/m")
    half.add_argument("--hold-front-on-rear", action="store_true",
                      help="hold the front law's gains on rear measurements at zero (as eqs 7.49, 7.51)")
    half.add_argument("--minus-spring", action="store_true",
                      help="the active law less the springs Ksf, Ksr (eq 7.51's note): gains for a "
                           "semi-active car designed as active (--car active)")
    half.add_argument("--into", type=Path, metavar="SCENARIO",
                      help="also write the HalfCarLimitedState parameters into this scenario's system")
    half.add_argument("--system", metavar="NAME", help="the system of --into whose controller gets the gains")

    export = commands.add_parser("export-ssp", help="write one system of a scenario as an SSP 1.0 archive",
                                 description="Write a scenario's system as an SSP 1.0 archive (SystemStructure.ssd, "
                                             "the FMUs, an SSV parameter set per component) for other FMI tools.")
    export.add_argument("scenario", type=Path, metavar="SCENARIO")
    export.add_argument("out", type=Path, metavar="OUT.ssp")
    export.add_argument("--system", metavar="NAME", help="the system to export (needed when there are several)")
    export.add_argument("--seed", type=int, help="road seed (default: the scenario's first)")
    export.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="override a scenario key first, as for run")

    run_ssp = commands.add_parser("run-ssp", help="run an SSP archive or folder with the master",
                                  description="Run an SSP 1.0 system with this master and write its recorded "
                                              "variables as CSV; what is not given comes from its DefaultExperiment.")
    run_ssp.add_argument("ssp", type=Path, metavar="SYSTEM.ssp")
    run_ssp.add_argument("--out", type=Path, required=True, metavar="RESULT.csv")
    run_ssp.add_argument("--stop-time", type=float)
    run_ssp.add_argument("--step", type=float)
    run_ssp.add_argument("--mode", choices=("ordered", "jacobi"))
    run_ssp.add_argument("--record", nargs="+", metavar="COMPONENT.VARIABLE",
                         help="what to record (default: every Real output)")

    identify = commands.add_parser(
        "identify-road", help="identify a road's G and p (eq 2.2) from measurements of a passive car (chapter 8)",
        description="Fit the road S(n) = G n^-p (eq 2.2; flat below --n-co) and optionally car parameters by least "
                    "squares: from a CSV of measured time histories, on the log PSDs over --band; or, with --rms, "
                    "from rms values (as Table 8.1, e.g. --rms orchestrator/data/table8_1.toml). Writes the "
                    "estimates with confidence intervals, the residuals and plots of measured against modelled "
                    "PSDs into --out.")
    identify.add_argument("measurements", type=Path, nargs="?", metavar="MEASUREMENTS.csv",
                          help="CSV with a header: time (s), body_acceleration (m/s^2), arm_acceleration (m/s^2), "
                               "suspension_displacement (m); uniformly sampled")
    identify.add_argument("--rms", type=Path, metavar="VALUES.toml",
                          help="fit from rms values instead (TOML: roads, each with its speed and runs; see "
                               "orchestrator/data/table8_1.toml); not with MEASUREMENTS.csv, --speed or --band")
    identify.add_argument("--speed", type=float, metavar="V", help="the run's speed in m/s (required with a CSV)")
    identify.add_argument("--vehicle", action="append", default=[], metavar="KEY=VALUE",
                          help="the car in SI, QuarterCarPassive names: Mb, Mw (kg), Ks, Kt (N/m), Cs, Ct (N.s/m); "
                               "default Table 3.1 (no tyre damping); repeatable or comma-separated, e.g. "
                               "--vehicle Mb=340,Ct=100 (chapter 8's car); with --rms it overrides the file's car")
    identify.add_argument("--band", type=float, nargs=2, metavar=("LO", "HI"),
                          help="fitted band in Hz (default 0.5 15); the record must span 10 periods of LO")
    identify.add_argument("--signals", metavar="NAMES",
                          help="comma-separated columns to fit (default all three: body_acceleration,"
                               "arm_acceleration,suspension_displacement)")
    identify.add_argument("--fit", default="G,p", metavar="NAMES",
                          help="fitted parameters, comma-separated: G and any of p, Mb, Mw, Ks, Cs, Kt, Ct "
                               "(default G,p); the others are held at their values")
    identify.add_argument("--p", type=float, metavar="P",
                          help="the slope when p is not fitted (default 3 with --rms, else 2.5)")
    identify.add_argument("--arm-position", type=float, metavar="R",
                          help="the arm accelerometer's position as a fraction of the way from the body to the "
                               "wheel: arm = (1 - R) body + R wheel acceleration (default 1/3, the thesis's)")
    identify.add_argument("--n-co", type=float, metavar="N",
                          help="road cut-off wavenumber in cycles/m below which the PSD is flat (default 0.005)")
    identify.add_argument("--confidence", type=float, default=0.95, help="interval level (default 0.95)")
    identify.add_argument("--out", type=Path, metavar="DIR",
                          help="results folder, replaced whole (default: results/identify-<file name>)")
    identify.add_argument("--write-scenario", type=Path, metavar="PATH",
                          help="also write a scenario with the identified road(s) and the car(s) as passive "
                               "systems, runnable with `python -m orchestrator run PATH`")
    return parser


def _identify_road(args) -> None:
    from orchestrator.identify import report, road
    from orchestrator.progress import read_bar

    with read_bar() as progress:
        found = road.identify_road(args.measurements, args.rms, speed=args.speed, vehicle=args.vehicle,
                                   band=args.band, signals=args.signals, fit=args.fit, p=args.p,
                                   arm_position=args.arm_position, n_co=args.n_co, confidence=args.confidence,
                                   out=args.out, scenario=args.write_scenario is not None, progress=progress)
    for line in found.summary:
        print(line)
    print(f"wrote {found.out}/: {', '.join(found.files)}", file=sys.stderr)
    if found.scenario is not None:
        print(f"wrote {report.write_scenario(args.write_scenario, found.scenario)}", file=sys.stderr)


def _export_ssp(args) -> None:
    from orchestrator.ssp.export import export_scenario

    out = export_scenario(args.scenario, args.out, system_name=args.system, seed=args.seed, overrides=args.overrides)
    print(f"wrote {out}", file=sys.stderr)


def _run_ssp(args) -> None:
    from orchestrator.ssp.run import run_ssp

    out = run_ssp(args.ssp, args.out, stop_time=args.stop_time, step=args.step, mode=args.mode, record=args.record)
    print(f"wrote {out}", file=sys.stderr)


def _run(args) -> int:
    if args.jobs < 1:
        raise ConfigError(f"--jobs {args.jobs}: a number of worker processes >= 1 is required")
    scheduler = _scheduler(args.scheduler)
    from orchestrator.progress import SweepBar, step_bar
    from orchestrator.study.execute import Executor, Options, return_freed_memory

    return_freed_memory()  # this process holds every system's result, made from each seed's and freed

    out = args.out or Path("results") / args.scenario.stem
    say = None if args.quiet else (lambda line: print(line, file=sys.stderr, flush=True))
    store = args.store or out.parent / ".sweeps" / out.name  # beside the results, which document.write replaces
    executor = Executor(Options(jobs=args.jobs, store=store, scheduler=scheduler, restart=args.restart,
                                progress=None if args.quiet else SweepBar(), status=say,
                                step_bar=None if args.quiet else step_bar))
    from orchestrator.report import folders
    from orchestrator.study.load import load

    loaded = load(args.scenario, args.overrides)  # a mistake in it leaves earlier results alone
    folders.prepare(out)  # an --out that cannot be replaced or written is refused before the run
    # the workers serve the simulations and the sweeps: forked now, they share the modules of the
    # simulations and the FMUs' checks the loading made, but carry none of the imports below (the
    # report's, matplotlib: this process draws the plots)
    with executor:
        executor.start()
        from orchestrator.study import document
        from orchestrator.study.run import run
        from orchestrator.study.system_plots import Drawing

        with Drawing(loaded) as drawing:  # here, while the workers simulate: they need no matplotlib
            result = run(loaded, executor, each_system=drawing)
    files = document.write(result, out, drawn=drawing.drawn)
    if say:
        say(f"wrote {out}/: {', '.join(files)}")
    if executor.failed:  # written, but not a complete result (a rerun retries the points not failed by the input)
        print(f"error: {executor.failed} sweep points failed (see {out}/report.md)", file=sys.stderr)
        return 1
    return 0


def _scheduler(address: str | None) -> str | None:
    """A Dask scheduler address as dask.distributed takes it: tcp://host:port (or tls://, ucx://, inproc://)."""
    import re
    if address is None:
        return None
    if not re.fullmatch(r"(tcp|tls|ucx|inproc)://[^\s/:]+(:\d{1,5})?/?|(tcp|tls|ucx)://\[[0-9a-fA-F:]+\]:\d{1,5}",
                        address):
        raise ConfigError(f"--scheduler {address}: a dask.distributed scheduler address is required, "
                          "e.g. tcp://127.0.0.1:8786")
    return address


def _fig92(args) -> None:
    from orchestrator.report.plots import fig92

    print(f"wrote {fig92(args.folders, args.out)}", file=sys.stderr)


def _design(args) -> None:
    from orchestrator.control.requests import QuarterCarRequest

    _check_into(args)
    _design_law(args, QuarterCarRequest(law=args.law, q1=args.q1, q2=args.q2, rho=args.rho, V=args.V, road=args.road,
                                        alpha=args.alpha, mb=args.mb, mw=args.mw, kt=args.kt))


def _design_half_car(args) -> None:
    from orchestrator.control.requests import HalfCarRequest

    _check_into(args)
    _design_law(args, HalfCarRequest(q_tyre=args.q_tyre, q_suspension=args.q_suspension, car=args.car,
                                     road=args.road, pade=args.pade, q_body=args.q_body, rho=args.rho, V=args.V,
                                     alpha=args.alpha, hold_front_on_rear=args.hold_front_on_rear,
                                     minus_spring=args.minus_spring))


def _check_into(args) -> None:
    if (args.into is None) != (args.system is None):
        raise ConfigError("--into and --system: give both (the scenario file and the system whose controller "
                          "gets the gains) or neither")


def _design_law(args, request) -> None:
    """Design the request's law, write it --into the scenario if asked, print it as JSON."""
    from orchestrator.study import edit

    # a scenario or system that cannot take the law is said before designing
    system = None if args.into is None else edit.controlled_system(args.into, args.system, request.controller)
    law = request.design()
    if system is not None:  # first, so that a failed write prints no design as if all went well
        differ = edit.car_differences(system, law.car)
        if differ:
            print(f"warning: {args.into}: system {args.system}'s car differs from the design model: "
                  f"{', '.join(differ)}", file=sys.stderr)
        edit.write_law(args.into, args.system, law.parameters)
        print(f"wrote the law into {args.into}, system {args.system}: controller_parameters", file=sys.stderr)
    print(json.dumps(law.summary, indent=2))


#: The exit status of each kind of error (the module docstring's list); 130 for an interrupt.
EXIT_STATUS = {ConfigError: 2, SimulationError: 1, NoSolutionError: 1, EnvironmentFault: 3}


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    try:
        status = {"run": _run, "design": _design, "design-half-car": _design_half_car, "export-ssp": _export_ssp,
                  "run-ssp": _run_ssp,
                  "fig92": _fig92, "identify-road": _identify_road}[args.command](args)
    except tuple(EXIT_STATUS) as exc:
        if args.debug:
            raise
        print(f"error: {exc}", file=sys.stderr)
        return next(status for kind, status in EXIT_STATUS.items() if isinstance(exc, kind))
    except KeyboardInterrupt:
        if args.debug:
            raise
        print("error: interrupted; nothing written, any earlier result kept", file=sys.stderr)
        return 130
    return status or 0
