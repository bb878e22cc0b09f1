"""Stepping speed of one road + semi-active car + Karnopp controller system at
a 1 ms communication step, each figure measured in the same run (run as a
script; pytest does not collect it):

    .venv/bin/python tests/benchmarks/bench_stepping.py [--repeats 5] [--duration 300]

(a) monolithic: the three models' own sources and the runtime's integrator in
    one C loop, signals passed as doubles, no FMI call (the physical limit of
    this design; tests/benchmarks/monolithic/);
(b) the native core (orchestrator.fmi.native) through the FMI API;
(c) the Python master;
(d) ecos on the exported SSP, where orchestrator.ssp.ecos is available.

Wall time per macro step is the marginal cost: the difference between a long
and a short run divided by the extra steps, so set-up (unzipping,
instantiation, initialisation) is not counted; simulated seconds per wall
second are from the long run, set-up included. Medians of --repeats runs.
Writes results/bench/bench.csv.
"""

from __future__ import annotations

import argparse
import csv
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))  # run from anywhere without installing

from orchestrator.fmi.master import simulate  # noqa: E402
from orchestrator.study.fmus import controller_connections  # noqa: E402
from orchestrator.fmi.system import Component, Connection, System  # noqa: E402

STEP = 1e-3
FMUS = ROOT / "fmus"
MONOLITHIC = Path(__file__).resolve().parent / "monolithic"
PARTS = {"road": "Road", "car": "QuarterCarSemiActive", "ctrl": "Karnopp"}


def system(duration: float) -> System:
    car, ctrl = FMUS / "QuarterCarSemiActive.fmu", FMUS / "Karnopp.fmu"
    return System([Component("road", FMUS / "Road.fmu", {"V": 20.0, "seed": 1, "length": 20.0 * duration}),
                   Component("car", car, {"T_valve": 0.01, "T_threshold": 0.01}), Component("ctrl", ctrl)],
                  [Connection("road.front_height", "car.road_height"),
                   Connection("road.front_velocity", "car.road_velocity")]
                  + [Connection(a, b) for a, b in controller_connections(car, ctrl)])


def build_monolithic(work: Path) -> Path:
    import fmpy
    headers = Path(fmpy.__file__).resolve().parent / "c-code"
    objects = []
    for name, model in PARTS.items():
        sources = ROOT / "build" / "fmu" / model / "sources"
        if not sources.exists():
            sys.exit(f"error: {sources} is missing: run `make fmus` first")
        obj = work / f"{name}.o"
        subprocess.run(["gcc", "-O2", "-std=c99", "-c", f"-I{sources}", f"-I{headers}", f"-I{MONOLITHIC}",
                        str(MONOLITHIC / f"{name}.c"), "-o", str(obj)], check=True)
        objects.append(str(obj))
    exe = work / "loop"
    subprocess.run(["gcc", "-O2", "-std=c99", str(MONOLITHIC / "loop.c"), *objects, "-lm", "-o", str(exe)], check=True)
    return exe


def run_monolithic(exe: Path, duration: float) -> tuple[float, np.ndarray]:
    """(wall seconds of the loop, body acceleration at every point)."""
    out = exe.with_suffix(".out")
    seconds, _ = subprocess.run([str(exe), str(duration), str(STEP), str(out)], check=True, capture_output=True,
                                text=True).stdout.split()
    return float(seconds), np.fromfile(out)


def run_master(engine: str, duration: float) -> tuple[float, np.ndarray]:
    t0 = time.perf_counter()
    frame = simulate(system(duration), duration, STEP, ["car.body_acceleration"], engine=engine)
    wall = time.perf_counter() - t0
    return wall, frame["car.body_acceleration"].to_numpy()


def run_ecos(duration: float):
    """Wall seconds of ecos on the exported SSP (its CSV written and read back, as a user would)."""
    import tempfile
    from orchestrator.ssp import ecos, export as ssp
    try:
        ecos.ecos_executable()
    except ecos.EcosUnavailable as exc:
        print(f"notice: ecos not measured: {exc}", file=sys.stderr)
        return None
    with tempfile.TemporaryDirectory() as tmp:
        archive = ssp.export_ssp(system(duration), Path(tmp) / "system.ssp", stop_time=duration, step=STEP)
        t0 = time.perf_counter()
        ecos.run_ecos(archive, stop_time=duration, step=STEP)
        return time.perf_counter() - t0, None


def measure(run, short: float, long: float, repeats: int) -> dict:
    walls_long, walls_short, result = [], [], None
    for _ in range(repeats):
        w, result = run(long)
        walls_long.append(w)
        walls_short.append(run(short)[0])
    long_wall, short_wall = statistics.median(walls_long), statistics.median(walls_short)
    per_step = (long_wall - short_wall) / ((long - short) / STEP)
    return {"per_step_us": 1e6 * per_step, "realtime": long / long_wall, "wall_s": long_wall, "result": result}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--duration", type=float, default=300.0, help="simulated seconds of the long runs")
    parser.add_argument("--scenario", default="condB", help="a scenario to time with `make scenario` ('' skips)")
    args = parser.parse_args()
    work = ROOT / "build" / "bench"
    work.mkdir(parents=True, exist_ok=True)
    exe = build_monolithic(work)
    long, short = args.duration, args.duration / 10
    rows = {"(a) monolithic C loop": measure(lambda d: run_monolithic(exe, d), short, long, args.repeats),
            "(b) native core": measure(lambda d: run_master("native", d), short, long, args.repeats),
            # the Python master is slow: a tenth of the duration, the same marginal cost per step
            "(c) Python master": measure(lambda d: run_master("python", d), short / 10, long / 10,
                                         max(1, args.repeats // 2))}
    ecos_run = run_ecos(10.0)
    if ecos_run is not None:
        rows["(d) ecos on the SSP"] = measure(lambda d: run_ecos(d), short / 10, long / 10, max(1, args.repeats // 2))
    scenario_wall = None
    if args.scenario:
        t0 = time.perf_counter()
        subprocess.run(["make", "-s", "scenario", f"NAME={args.scenario}"], cwd=ROOT, check=True,
                       stdout=subprocess.DEVNULL)
        scenario_wall = time.perf_counter() - t0
    out = ROOT / "results" / "bench"
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "bench.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["engine", "wall_us_per_macro_step", "simulated_s_per_wall_s", "wall_s_long_run",
                         "simulated_s_long_run"])
        for name, r in rows.items():
            simulated = long / 10 if name.startswith(("(c)", "(d)")) else long
            writer.writerow([name, f"{r['per_step_us']:.3f}", f"{r['realtime']:.1f}", f"{r['wall_s']:.3f}", simulated])
        if scenario_wall is not None:
            writer.writerow([f"make scenario NAME={args.scenario}", "", "", f"{scenario_wall:.2f}", ""])
    print(f"road + semi-active car + Karnopp, step {STEP * 1e3:g} ms, medians of {args.repeats} runs")
    print(f"{'engine':26s} {'us/step':>9s} {'sim s/wall s':>13s}")
    for name, r in rows.items():
        print(f"{name:26s} {r['per_step_us']:9.3f} {r['realtime']:13.1f}")
    a, b, c = (rows[k]["per_step_us"] for k in ("(a) monolithic C loop", "(b) native core", "(c) Python master"))
    print(f"native / monolithic = {b / a:.2f} (target <= 2.0); Python / native = {c / b:.1f} (target >= 10)")
    if "(d) ecos on the SSP" in rows:
        print(f"ecos / native = {rows['(d) ecos on the SSP']['per_step_us'] / b:.2f} (target >= 2)")
    same = np.array_equal(rows["(a) monolithic C loop"]["result"], rows["(b) native core"]["result"])
    print(f"monolithic loop and native core give {'bit-identical' if same else 'DIFFERENT'} body accelerations")
    if scenario_wall is not None:
        print(f"make scenario NAME={args.scenario}: {scenario_wall:.1f} s wall (target for condB: < 20 s)")
    print(f"wrote {out / 'bench.csv'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
