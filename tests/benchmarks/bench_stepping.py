"""Stepping speed of three co-simulated systems at a 1 ms communication step,
each figure measured in the same run, the engines interleaved (run as a
script; pytest does not collect it, tests/test_benchmarks_quick.py runs its
--quick mode):

    .venv/bin/python tests/benchmarks/bench_stepping.py [--repeats 5] [--duration 300]

The systems: road + semi-active quarter car (valve threshold and lag) +
Karnopp; road + active quarter car + StateFeedback; road + active half car +
HalfCarLimitedState (the law AU of scenarios/ch7.toml, the rear wheel on the
road's exactly delayed track). For each:

(b) the native core (orchestrator.fmi.native) through the FMI API: the CPU
    time of its stepping loop (from the master's first progress report to its
    last, so unzipping, instantiation and initialisation are not counted);
(e) loop (e), tests/benchmarks/handwritten/: the same equations, road
    interpolation, valve logic and RK4 substeps written out by hand in one
    minimal C loop (no runtime, no FMI), checked to give (b)'s results;

and for the semi-active system also
(a) monolithic: the three models' own sources and the runtime's integrator in
    one C loop, signals passed as doubles, no FMI call
    (tests/benchmarks/monolithic/), checked bit-identical with (b);
(c) the Python master;
(d) ecos on the exported SSP, where orchestrator.ssp.ecos is available
    (its whole run, over a short and a long duration: the marginal cost).

Per macro step: the CPU time of the thread that steps (the machine is shared:
wall time would count the other jobs' time slices; ecos, a process of its
own, is timed by its wall time), medians of --repeats runs; the targets (native <= 1.5x (e) for
every system, ...) are printed with whether each is met, and beside each ratio the range of the
ratios of single rounds (a round runs native and (e) back to back): on this shared machine the
native core's time moves with the other tenants' load much more than loop (e)'s does. A results
check that fails makes the script exit 1. Writes results/bench/bench.csv (not with --quick).
"""

from __future__ import annotations

import argparse
import csv
import os
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))  # run from anywhere without installing

from orchestrator.fmi.master import simulate  # noqa: E402
from orchestrator.study.fmus import controller_connections  # noqa: E402
from orchestrator.fmi.system import Component, Connection, System  # noqa: E402

STEP = 1e-3
FMUS = ROOT / "fmus"
HERE = Path(__file__).resolve().parent
MONOLITHIC = HERE / "monolithic"
HANDWRITTEN = HERE / "handwritten"
PARTS = {"road": "Road", "car": "QuarterCarSemiActive", "ctrl": "Karnopp"}
NATIVE_TARGET = 1.5  # issue 19: the native core within 1.5x of loop (e), per macro step
#: the law AU of scenarios/ch7.toml (eqs 7.48-7.51 as printed, SI)
AU_GAINS = {"Kf_front_deflection": -21110.0, "Kf_rear_deflection": 180.0, "Kf_front_wheel_velocity": -940.0,
            "Kf_front_body_velocity": 4550.0, "Kf_rear_wheel_velocity": 0.0, "Kf_rear_body_velocity": 50.0,
            "Kr_front_deflection": 170.0, "Kr_rear_deflection": -22940.0, "Kr_front_wheel_velocity": 0.0,
            "Kr_front_body_velocity": 50.0, "Kr_rear_wheel_velocity": -970.0, "Kr_rear_body_velocity": 4310.0}
HALF_CAR_WHEELBASE = 1.25 + 1.51  # a + b of HalfCarActive's defaults: the road's rear wheel is this far behind


@dataclass(frozen=True)
class Bench:
    """One system: its FMUs and parameters, what is recorded, and its loop (e)."""

    name: str
    car: str
    ctrl: str
    car_parameters: dict
    ctrl_parameters: dict
    road: list            # (road output, car input)
    record: list
    handwritten: str      # the program in tests/benchmarks/handwritten/
    wheelbase: float = 0.0

    def system(self, duration: float) -> System:
        car, ctrl = FMUS / f"{self.car}.fmu", FMUS / f"{self.ctrl}.fmu"
        road = {"V": 20.0, "seed": 1, "length": 20.0 * duration, "wheelbase": self.wheelbase}
        return System([Component("road", FMUS / "Road.fmu", road), Component("car", car, dict(self.car_parameters)),
                       Component("ctrl", ctrl, dict(self.ctrl_parameters))],
                      [Connection(a, b) for a, b in self.road]
                      + [Connection(a, b) for a, b in controller_connections(car, ctrl)])


QUARTER_ROAD = [("road.front_height", "car.road_height"), ("road.front_velocity", "car.road_velocity")]
HALF_ROAD = [("road.front_height", "car.front_road_height"), ("road.front_velocity", "car.front_road_velocity"),
             ("road.rear_height", "car.rear_road_height"), ("road.rear_velocity", "car.rear_road_velocity")]
BENCHES = [
    Bench("road + semi-active car + Karnopp", "QuarterCarSemiActive", "Karnopp",
          {"T_valve": 0.01, "T_threshold": 0.01}, {}, QUARTER_ROAD, ["car.body_acceleration"], "semi_active"),
    Bench("road + active car + StateFeedback", "QuarterCarActive", "StateFeedback", {}, {}, QUARTER_ROAD,
          ["car.body_acceleration"], "active"),
    Bench("road + half car + HalfCarLimitedState", "HalfCarActive", "HalfCarLimitedState", {}, AU_GAINS, HALF_ROAD,
          ["car.front_body_acceleration", "car.rear_body_acceleration"], "half_car", HALF_CAR_WHEELBASE),
]


def compile_flags() -> list[str]:
    """The optimisation the FMUs are built with (models/fmu_build.py), so loops (a) and (e) are compiled alike."""
    import fmpy
    sys.path.insert(0, str(ROOT / "models"))
    from fmu_build import CFLAGS
    optimisation = [flag for flag in CFLAGS if flag.startswith("-O")]
    return [*optimisation, "-std=c99", f"-I{Path(fmpy.__file__).resolve().parent / 'c-code'}"]


def build_monolithic(work: Path) -> Path:
    objects = []
    for name, model in PARTS.items():
        sources = ROOT / "build" / "fmu" / model / "sources"
        if not sources.exists():
            sys.exit(f"error: {sources} is missing: run `make fmus` first")
        obj = work / f"{name}.o"
        subprocess.run(["gcc", *compile_flags(), "-c", f"-I{sources}", f"-I{MONOLITHIC}",
                        str(MONOLITHIC / f"{name}.c"), "-o", str(obj)], check=True)
        objects.append(str(obj))
    exe = work / "loop"
    subprocess.run(["gcc", *compile_flags(), str(MONOLITHIC / "loop.c"), *objects, "-lm", "-o", str(exe)], check=True)
    return exe


def build_handwritten(work: Path, program: str) -> Path:
    """Loop (e) of one system, with the optimisation the FMUs are built with (no -march)."""
    exe = work / f"handwritten-{program}"
    subprocess.run(["gcc", *compile_flags(), f"-I{ROOT / 'models' / 'Road'}", str(HANDWRITTEN / f"{program}.c"),
                    "-lm", "-o", str(exe)], check=True)
    return exe


def parameter_file(bench: Bench, duration: float, path: Path) -> Path:
    """Every parameter of the system's FMUs as loop (e) reads it: the start value, or the value the system sets."""
    from orchestrator.fmi.system import model_description
    lines = []
    for comp in bench.system(duration).components:
        for v in model_description(comp.fmu).modelVariables:
            if v.causality != "parameter" or v.type == "String":
                continue
            value = comp.parameters.get(v.name, v.start)
            lines.append(f"{comp.name}.{v.name} {float(value)!r}")
    path.write_text("\n".join(lines) + "\n")
    return path


def run_program(exe: Path, args: list, columns: int) -> tuple[float, np.ndarray]:
    """(CPU seconds per macro step of the program's loop, its recorded outputs, one row per point)."""
    out = exe.with_suffix(".out")
    seconds, steps = subprocess.run([str(exe), *map(str, args), str(out)], check=True, capture_output=True,
                                    text=True).stdout.split()
    return float(seconds) / int(steps), np.fromfile(out).reshape(-1, columns)


def run_native(bench: Bench, duration: float, engine: str = "native") -> tuple[float, np.ndarray]:
    """(CPU seconds per macro step of the master's stepping loop, the recorded outputs)."""
    marks = {}

    def progress(done, total):  # called in the thread that steps
        marks.setdefault(done, time.thread_time())
        marks["total"] = total

    frame = simulate(bench.system(duration), duration, STEP, bench.record, engine=engine, progress=progress)
    seconds = marks[marks["total"]] - marks[0]
    return seconds / marks["total"], frame[bench.record].to_numpy()


def run_ecos(duration: float):
    """Wall seconds of ecos on the exported SSP (its CSV written and read back, as a user would)."""
    import tempfile
    from orchestrator.ssp import ecos, export as ssp
    with tempfile.TemporaryDirectory() as tmp:
        archive = ssp.export_ssp(BENCHES[0].system(duration), Path(tmp) / "system.ssp", stop_time=duration, step=STEP)
        t0 = time.perf_counter()
        ecos.run_ecos(archive, stop_time=duration, step=STEP)
        return time.perf_counter() - t0


def ecos_available() -> bool:
    from orchestrator.ssp import ecos
    try:
        ecos.ecos_executable()
    except ecos.EcosUnavailable as exc:
        print(f"notice: ecos not measured: {exc}", file=sys.stderr)
        return False
    return True


def agreement(ours: np.ndarray, native: np.ndarray) -> tuple[bool, str]:
    """Whether loop (e) gives the native core's results to rounding, and how closely."""
    if ours.shape != native.shape:
        return False, f"DIFFERENT shapes {ours.shape} and {native.shape}"
    if np.array_equal(ours, native):
        return True, "bit-identical"
    scale = float(np.sqrt(np.mean(native ** 2)))
    worst = float(np.max(np.abs(ours - native)))
    return worst <= 1e-12 * scale, f"max |difference| {worst:.3g} = {worst / scale:.3g} of the rms"


def verdict(met: bool) -> str:
    return "met" if met else "NOT met"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--duration", type=float, default=300.0, help="simulated seconds of the C runs")
    parser.add_argument("--scenario", default="condB", help="a scenario to time with `make scenario` ('' skips)")
    parser.add_argument("--quick", action="store_true",
                        help="one run of 2 s each, no scenario, nothing written, the results still checked: "
                             "what tests/test_benchmarks_quick.py runs (the timings mean nothing)")
    args = parser.parse_args()
    if args.quick:
        args.repeats, args.duration, args.scenario = 1, 2.0, ""
    work = ROOT / "build" / "bench"
    work.mkdir(parents=True, exist_ok=True)
    monolithic = build_monolithic(work)
    programs = {b.name: build_handwritten(work, b.handwritten) for b in BENCHES}
    parameters = {b.name: parameter_file(b, args.duration, work / f"{b.handwritten}.parameters") for b in BENCHES}
    slow = args.duration / 10  # the Python master and ecos: the same cost per step over a tenth of the time
    with_ecos = ecos_available()

    times: dict[tuple[str, str], list[float]] = {}
    results: dict[tuple[str, str], np.ndarray] = {}

    def keep(system: str, engine: str, run) -> None:
        per_step, result = run()
        times.setdefault((system, engine), []).append(per_step)
        results[(system, engine)] = result

    first = BENCHES[0].name
    for _ in range(args.repeats):  # interleaved: every engine sees the machine as it is in this round
        for b in BENCHES:
            keep(b.name, "native", lambda: run_native(b, args.duration))
            keep(b.name, "e", lambda: run_program(programs[b.name], [parameters[b.name], args.duration, STEP],
                                                   len(b.record)))
        keep(first, "monolithic", lambda: run_program(monolithic, [args.duration, STEP], 1))
        keep(first, "python", lambda: run_native(BENCHES[0], slow, "python"))
        if with_ecos:
            walls = (run_ecos(slow / 10), run_ecos(slow))
            times.setdefault((first, "ecos"), []).append((walls[1] - walls[0]) / ((slow - slow / 10) / STEP))
    us = {key: 1e6 * statistics.median(values) for key, values in times.items()}

    ok = True
    print(f"CPU us per macro step, step {STEP * 1e3:g} ms, medians of {args.repeats} interleaved runs, "
          f"{args.duration:g} s simulated (Python master and ecos: {slow:g} s)")
    print(f"{'system':40s} {'native':>8s} {'(e)':>8s} {'monolithic':>10s} {'native/(e)':>11s} {'monolithic/(e)':>15s}")
    for b in BENCHES:
        native, e = us[(b.name, "native")], us[(b.name, "e")]
        mono = us.get((b.name, "monolithic"))
        print(f"{b.name:40s} {native:8.3f} {e:8.3f} {mono if mono else float('nan'):10.3f} {native / e:11.2f} "
              f"{mono / e if mono else float('nan'):15.2f}")
    for b in BENCHES:
        ratio = us[(b.name, "native")] / us[(b.name, "e")]
        # each round's native and (e) run back to back: how far the machine moved the ratio between rounds
        rounds = [n / e for n, e in zip(times[(b.name, "native")], times[(b.name, "e")])]
        print(f"target native <= {NATIVE_TARGET:g}x (e), {b.name}: {ratio:.2f}x, {verdict(ratio <= NATIVE_TARGET)} "
              f"(rounds {min(rounds):.2f}-{max(rounds):.2f}x)")
    for b in BENCHES:
        same, how = agreement(results[(b.name, "e")], results[(b.name, "native")])
        ok &= same
        print(f"loop (e) and native core, {b.name}: {how}{'' if same else ' (CHECK FAILED)'}")
    same = np.array_equal(results[(first, "monolithic")], results[(first, "native")])
    ok &= same
    print(f"monolithic loop and native core, {first}: {'bit-identical' if same else 'DIFFERENT (CHECK FAILED)'}")
    a, b_, c = us[(first, "monolithic")], us[(first, "native")], us[(first, "python")]
    print(f"{first}: monolithic {a:.3f}, Python master {c:.3f} us per step; native / monolithic = {b_ / a:.2f} "
          f"(target <= 2.0: {verdict(b_ / a <= 2.0)}); Python / native = {c / b_:.1f} (target >= 10: "
          f"{verdict(c / b_ >= 10)})")
    if with_ecos:
        d = us[(first, "ecos")]
        print(f"{first}: ecos {d:.3f} us per step; ecos / native = {d / b_:.2f} (target >= 2: {verdict(d / b_ >= 2)})")
    scenario_wall = None
    if args.scenario:
        t0 = time.perf_counter()
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))}
        subprocess.run(["make", "-s", "scenario", f"NAME={args.scenario}", f"PY={sys.executable}", "STAMP="],
                       cwd=ROOT, check=True, stdout=subprocess.DEVNULL, env=env)  # this tree's orchestrator
        scenario_wall = time.perf_counter() - t0
        print(f"make scenario NAME={args.scenario}: {scenario_wall:.1f} s wall (target for condB: <= 6 s: "
              f"{verdict(scenario_wall <= 6.0)})")
    if not args.quick:
        out = ROOT / "results" / "bench"
        out.mkdir(parents=True, exist_ok=True)
        with open(out / "bench.csv", "w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(["system", "engine", "wall_us_per_macro_step", "repeats", "simulated_s"])
            for (system_name, engine), value in us.items():
                simulated = slow if engine in ("python", "ecos") else args.duration
                writer.writerow([system_name, engine, f"{value:.4f}", args.repeats, simulated])
            if scenario_wall is not None:
                writer.writerow([f"make scenario NAME={args.scenario}", "wall_s", f"{scenario_wall:.2f}", 1, ""])
        print(f"wrote {out / 'bench.csv'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
