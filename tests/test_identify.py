"""`python -m orchestrator identify-road` (thesis chapter 8): roads identified from
co-simulated measurements with noise, from Table 8.1's rms values, the identified
road written as a scenario, and the one-line errors of malformed input."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from conftest import ROOT, fmu_path
from orchestrator import cli
from orchestrator.errors import ConfigError
from orchestrator.fmi.master import simulate
from orchestrator.fmi.system import Component, Connection, System
from orchestrator.study import load as loader

#: Chapter 8's car: Table 3.1 with a 340 kg body and 0.1 kNs/m tyre damping.
CAR = {"Mb": 340.0, "Ct": 100.0}
#: Known roads: (G, p, V m/s, Cs N.s/m); the thesis's smooth and poor minor roads, chapter 3's road.
ROADS = [(7e-9, 3.0, 31.3, 1500.0), (2e-7, 3.0, 17.9, 800.0), (5e-6, 2.5, 20.0, 1500.0)]
#: Two road periods' worth of record is not needed: one period (the Road FMU's profile is
#: periodic with length V x DURATION) of 327.68 s at a 2 ms step (500 Hz samples).
DURATION, STEP, WARMUP = 327.68, 0.002, 5.0
NOISE = 0.03  # white measurement noise, fraction of each signal's standard deviation
ARM = 1.0 / 3.0
HEADER = ["time", "body_acceleration", "arm_acceleration", "suspension_displacement"]


@pytest.fixture(autouse=True)
def fmus_built():
    fmu_path("Road"), fmu_path("QuarterCarPassive")


def synthesise(G, p, V, Cs, seed=1, car=CAR, duration=DURATION):
    """Measurements of the co-simulated Road + QuarterCarPassive, with noise: columns of HEADER."""
    system = System([Component("road", ROOT / "fmus" / "Road.fmu",
                               {"G": G, "p": p, "n_co": 0.005, "V": V, "seed": seed, "length": V * duration}),
                     Component("car", ROOT / "fmus" / "QuarterCarPassive.fmu", {**car, "Cs": Cs})],
                    [Connection("road.front_height", "car.road_height"),
                     Connection("road.front_velocity", "car.road_velocity")])
    frame = simulate(system, stop_time=WARMUP + duration, step=STEP, record_from=WARMUP,
                     record=["car.body_acceleration", "car.wheel_acceleration", "car.suspension_deflection"])
    body, wheel = frame["car.body_acceleration"].to_numpy(), frame["car.wheel_acceleration"].to_numpy()
    signals = [body, (1 - ARM) * body + ARM * wheel, frame["car.suspension_deflection"].to_numpy()]
    rng = np.random.default_rng(seed)
    noisy = [x + NOISE * x.std() * rng.standard_normal(x.size) for x in signals]
    return np.column_stack([frame["time"].to_numpy()[:-1], *(x[:-1] for x in noisy)])  # one period exactly


def write_csv(path, rows, header=HEADER):
    with open(path, "w", newline="") as fh:
        fh.write("# synthesised by tests/test_identify.py\n")
        fh.write(",".join(header) + "\n")
        np.savetxt(fh, rows, delimiter=",", fmt="%.10g")
    return path


def run(capsys, *args):
    status = cli.main([str(a) for a in args])
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def read_estimates(folder):
    with open(folder / "estimates.csv") as fh:
        return {row["parameter"]: row for row in csv.DictReader(fh)}


def one_error(capsys, *args):
    status, _, err = run(capsys, *args)
    lines = err.strip().splitlines()
    assert status == 2, err
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in err, err
    return lines[0]


# --------------------------------------------------------------------- round trip

@pytest.fixture(scope="module")
def measured(tmp_path_factory):
    folder = tmp_path_factory.mktemp("measured")
    return {road: write_csv(folder / f"road{k}.csv", synthesise(*road)) for k, road in enumerate(ROADS)}


@pytest.mark.parametrize("road", ROADS, ids=lambda r: f"G{r[0]:g}-p{r[1]:g}")
def test_round_trip_identifies_g_and_p(capsys, tmp_path, measured, road):
    G, p, V, Cs = road
    out = tmp_path / "out"
    status, stdout, err = run(capsys, "identify-road", measured[road], "--speed", V, "--vehicle", "Mb=340,Ct=100",
                              "--vehicle", f"Cs={Cs}", "--out", out)
    assert status == 0, err
    estimates = read_estimates(out)
    g, slope = estimates["G"], estimates["p"]
    assert float(g["value"]) == pytest.approx(G, rel=0.05)
    assert abs(float(slope["value"]) - p) < 0.1
    assert float(g["lo"]) < float(g["value"]) < float(g["hi"]) and float(slope["lo"]) < float(slope["value"]) < float(slope["hi"])
    assert float(g["lo"]) <= G <= float(g["hi"]), "the 95 % interval on G misses the true value"
    assert estimates["Mb"]["fitted"] == "false" and float(estimates["Mb"]["value"]) == 340.0
    assert sorted(p.name for p in out.iterdir()) == [".suspension-cosim-results", "estimates.csv", "psd.csv",
                                                     "psd.png", "report.md"]
    assert not list(tmp_path.glob(".*partial*"))
    report = (out / "report.md").read_text()
    assert "fit residual" in report and "![measured and modelled PSDs](psd.png)" in report
    assert stdout.startswith("G = ")


def test_round_trip_fits_body_mass_and_tyre_damping(capsys, tmp_path, measured):
    """Starting from Table 3.1 (317.5 kg, no tyre damping), the chapter-8 adjustments are found."""
    G, p, V, Cs = road = ROADS[2]
    out = tmp_path / "out"
    status, _, err = run(capsys, "identify-road", measured[road], "--speed", V, "--fit", "G,p,Mb,Ct",
                         "--out", out)
    assert status == 0, err
    e = read_estimates(out)
    assert float(e["G"]["value"]) == pytest.approx(G, rel=0.05)
    assert abs(float(e["p"]["value"]) - p) < 0.1
    assert float(e["Mb"]["value"]) == pytest.approx(340.0, rel=0.02) and e["Mb"]["fitted"] == "true"
    assert float(e["Ct"]["lo"]) <= 100.0 <= float(e["Ct"]["hi"])


def test_identified_road_becomes_a_scenario_that_runs(capsys, tmp_path, measured):
    G, p, V, Cs = road = ROADS[1]
    path = tmp_path / "scenarios" / "identified.toml"
    status, _, err = run(capsys, "identify-road", measured[road], "--speed", V, "--vehicle", f"Mb=340,Ct=100,Cs={Cs}",
                         "--out", tmp_path / "out", "--write-scenario", path)
    assert status == 0, err
    estimates = read_estimates(tmp_path / "out")
    loaded = loader.load(path)
    (system,) = loaded.systems
    assert system.road_values["G"] == pytest.approx(float(estimates["G"]["value"]), rel=1e-6)
    assert system.road_values["p"] == pytest.approx(float(estimates["p"]["value"]), rel=1e-6)
    assert system.road_values["V"] == V
    assert {k: system.vehicle_values[k] for k in ("Mb", "Ct", "Cs", "Ks")} == {"Mb": 340.0, "Ct": 100.0, "Cs": Cs,
                                                                              "Ks": 22000.0}
    status, _, err = run(capsys, "run", path, "--out", tmp_path / "run", "--quiet", "--jobs", "1",
                         "--set", "simulation.duration=40.96", "--set", "analysis.batches=2",
                         "--set", "simulation.seeds=[1]")
    assert status == 0, err
    metrics = (tmp_path / "run" / "metrics.csv").read_text().splitlines()
    assert metrics[1].startswith("identified,")


# ------------------------------------------------------------------ Table 8.1

TABLE_8_1 = {  # road: (soft, normal), each (body acc m/s^2, arm acc m/s^2, displacement m), thesis G
    "A": ((0.444, 1.130, 0.0059), (0.399, 0.655, 0.0042), 7e-9),
    "B": ((1.150, 1.210, 0.0156), (0.938, 0.943, 0.0108), 8e-8),
    "C": ((0.918, 1.370, 0.0134), (0.868, 1.390, 0.0113), 2e-7),
}


def test_table_8_1_data_is_the_thesis_table():
    from orchestrator.identify import fit as identify

    data = identify.read_rms(identify.TABLE8_1)
    assert [r.name for r in data.roads] == ["A", "B", "C"]
    assert [r.V for r in data.roads] == [31.3, 22.4, 17.9]
    assert data.vehicle["Mb"] == 340.0 and data.vehicle["Ct"] == 100.0 and data.arm_position == pytest.approx(1 / 3)
    for road in data.roads:
        soft, normal, G = TABLE_8_1[road.name]
        assert [run.vehicle["Cs"] for run in road.runs] == [800.0, 1500.0]
        for run, values in zip(road.runs, (soft, normal)):
            assert tuple(run.values.values()) == values
        assert road.thesis["G"] == G and road.thesis["p"] == 3.0


def test_identification_from_table_8_1_rms_values(capsys, tmp_path):
    out = tmp_path / "table8_1"
    path = tmp_path / "roads.toml"
    status, stdout, err = run(capsys, "identify-road", "--rms", ROOT / "orchestrator" / "data" / "table8_1.toml",
                              "--out", out, "--write-scenario", path)
    assert status == 0, err
    assert len(stdout.strip().splitlines()) == 3
    with open(out / "estimates.csv") as fh:
        rows = list(csv.DictReader(fh))
    for name, (_, _, G) in TABLE_8_1.items():
        g = next(r for r in rows if r["fit"] == name and r["parameter"] == "G")
        fixed = next(r for r in rows if r["fit"] == f"{name} (thesis p)" and r["parameter"] == "G")
        assert float(g["thesis"]) == G
        assert float(g["lo"]) < float(g["value"]) < float(g["hi"])
        # Least squares: the fitted residual is no larger than at the thesis's estimates, nor than with p held.
        assert float(g["residual"]) <= float(g["thesis_residual"]) + 1e-9
        assert float(g["residual"]) <= float(fixed["residual"]) + 1e-9
        assert float(fixed["residual"]) <= float(g["thesis_residual"]) + 1e-9
    report = (out / "report.md").read_text()
    for name in TABLE_8_1:
        assert f"| {name} | " in report and f"| {name}, p held at the thesis's |" in report
    assert "| 7e-09 |" in report and "| 8e-08 |" in report and "| 2e-07 |" in report
    assert "residual at thesis's G, p" in report
    assert [s.name for s in loader.load(path).systems] == ["A-soft", "A-normal", "B-soft", "B-normal",
                                                             "C-soft", "C-normal"]
    assert sorted(p.name for p in out.iterdir()) == [".suspension-cosim-results", "estimates.csv", "psd_A.png",
                                                     "psd_B.png", "psd_C.png", "report.md", "rms.csv"]


# ------------------------------------------------------------ malformed input

@pytest.fixture(scope="module")
def good_rows():
    t = np.arange(4000) * 0.01
    rng = np.random.default_rng(3)
    return np.column_stack([t, rng.standard_normal(t.size), rng.standard_normal(t.size),
                            1e-3 * rng.standard_normal(t.size)])


def test_missing_column(capsys, tmp_path, good_rows):
    path = write_csv(tmp_path / "m.csv", good_rows[:, :3], HEADER[:3])
    line = one_error(capsys, "identify-road", path, "--speed", 20, "--out", tmp_path / "out")
    assert f"{path}: column suspension_displacement: missing" in line and "required: time (s)" in line
    assert not (tmp_path / "out").exists()


def test_non_numeric_value(capsys, tmp_path, good_rows):
    path = write_csv(tmp_path / "m.csv", good_rows)
    lines = path.read_text().splitlines()
    fields = lines[10].split(",")
    fields[2] = "1.2.3"
    lines[10] = ",".join(fields)
    path.write_text("\n".join(lines) + "\n")
    line = one_error(capsys, "identify-road", path, "--speed", 20)
    assert line.endswith(f'{path}: line 11, column arm_acceleration = "1.2.3": not a finite number; '
                         "a number in m/s^2 is required")


def test_non_monotonic_time(capsys, tmp_path, good_rows):
    rows = good_rows.copy()
    rows[100, 0] = rows[98, 0]
    line = one_error(capsys, "identify-road", write_csv(tmp_path / "m.csv", rows), "--speed", 20)
    assert "line 103, column time = 0.98: does not increase (the row before has 0.99)" in line


def test_non_uniform_time(capsys, tmp_path, good_rows):
    rows = np.delete(good_rows, 500, axis=0)  # a dropped sample
    line = one_error(capsys, "identify-road", write_csv(tmp_path / "m.csv", rows), "--speed", 20)
    assert "line 503, column time = 5.01: a step of 0.02 s from the row before, where the record's step is 0.01 s" in line and "uniformly sampled times are required" in line


def test_record_too_short_for_the_band(capsys, tmp_path, good_rows):
    path = write_csv(tmp_path / "m.csv", good_rows[:1000])  # 10 s
    line = one_error(capsys, "identify-road", path, "--speed", 20, "--band", 0.5, 15)
    assert f"{path}: the record is 10 s long, too short for --band 0.5 15: 10 periods of the lower edge (20 s)" in line


def test_band_beyond_nyquist(capsys, tmp_path, good_rows):
    path = write_csv(tmp_path / "m.csv", good_rows)
    line = one_error(capsys, "identify-road", path, "--speed", 20, "--band", 0.5, 60)
    assert "--band 0.5 60: the upper edge is above the Nyquist frequency 50 Hz" in line and str(path) in line
    line = one_error(capsys, "identify-road", path, "--speed", 20, "--band", 2, 1)
    assert "--band 2 1: LOW HIGH in Hz with 0 < LOW < HIGH is required" in line


@pytest.mark.parametrize("speed", ["-5", "0", "nan", "500"])
def test_bad_speed(capsys, tmp_path, good_rows, speed):
    line = one_error(capsys, "identify-road", write_csv(tmp_path / "m.csv", good_rows), "--speed", speed)
    assert f"--speed {float(speed)}: a speed in m/s between 0.01 and 200 is required" in line


def test_missing_speed_file_and_option_mistakes(capsys, tmp_path, good_rows):
    path = write_csv(tmp_path / "m.csv", good_rows)
    assert "--speed: missing" in one_error(capsys, "identify-road", path)
    assert one_error(capsys, "identify-road", tmp_path / "none.csv", "--speed", 20).endswith(
        "none.csv: no such measurements file")
    assert "--vehicle Mq=340: unknown car parameter; allowed: Mb (kg)" in one_error(
        capsys, "identify-road", path, "--speed", 20, "--vehicle", "Mq=340")
    assert "--vehicle Mb=-3: a finite number > 0 in kg is required" in one_error(
        capsys, "identify-road", path, "--speed", 20, "--vehicle", "Mb=-3")
    assert "--fit G,q: q cannot be fitted; allowed: G, p, Mb" in one_error(
        capsys, "identify-road", path, "--speed", 20, "--fit", "G,q")
    assert "--arm-position 1.5" in one_error(capsys, "identify-road", path, "--speed", 20, "--arm-position", 1.5)
    assert "give either MEASUREMENTS.csv" in one_error(capsys, "identify-road")
    assert "--speed: not used with --rms" in one_error(capsys, "identify-road", "--rms", tmp_path / "x.toml",
                                                       "--speed", 20)
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "keep.txt").write_text("precious\n")
    assert "not a results folder" in one_error(capsys, "identify-road", path, "--speed", 20,
                                               "--out", tmp_path / "notes")
    assert (tmp_path / "notes" / "keep.txt").read_text() == "precious\n"


def test_malformed_rms_file(capsys, tmp_path):
    text = (ROOT / "orchestrator" / "data" / "table8_1.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("body_acceleration = 1.150", 'body_acceleration = "1.150"'))
    assert one_error(capsys, "identify-road", "--rms", bad).endswith(
        f"{bad}: roads[1].runs[0].body_acceleration = '1.150': an rms value > 0 in m/s^2 is required")
    bad.write_text(text.replace("speed = 22.4", "sped = 22.4"))
    assert f"{bad}: roads[1].sped = 22.4: unknown key; allowed keys: name, description, speed" in one_error(
        capsys, "identify-road", "--rms", bad)
    bad.write_text(text.replace("vehicle = { Cs = 800.0 }", "vehicle = { Cs = -800.0 }", 1))
    assert f"{bad}: roads[0].runs[0].vehicle.Cs = -800.0: a finite number >= 0 in N.s/m is required" in one_error(
        capsys, "identify-road", "--rms", bad)
    assert one_error(capsys, "identify-road", "--rms", tmp_path / "none.toml").endswith(
        "none.toml: no such rms-values file")


def test_notes_and_blank_lines_among_the_rows_are_skipped(tmp_path, good_rows):
    # the C parser reads plain rows; a file with notes or blank lines among them is read line by
    # line, to the same values, and a time error names the line it is on
    from orchestrator.identify import measurements

    plain = measurements.read_csv(write_csv(tmp_path / "plain.csv", good_rows))
    lines = (tmp_path / "plain.csv").read_text().splitlines()
    lines[50:50] = ["# a note among the rows", "", "   "]
    noted = tmp_path / "noted.csv"
    noted.write_text("\n".join(lines) + "\n")
    read = measurements.read_csv(noted)
    assert np.array_equal(read.time, plain.time)
    assert all(np.array_equal(read.signals[s], plain.signals[s]) for s in plain.signals)
    rows = good_rows.copy()
    rows[100, 0] = rows[98, 0]
    lines = write_csv(tmp_path / "bad.csv", rows).read_text().splitlines()
    lines[50:50] = ["# a note among the rows", ""]
    (tmp_path / "bad.csv").write_text("\n".join(lines) + "\n")
    with pytest.raises(ConfigError, match="line 105, column time = 0.98: does not increase"):
        measurements.read_csv(tmp_path / "bad.csv")


def test_reading_reports_its_progress_to_the_end_of_the_file(tmp_path, good_rows):
    from orchestrator.identify import measurements

    path = write_csv(tmp_path / "m.csv", good_rows)
    seen = []
    measurements.read_csv(path, progress=lambda done, size: seen.append((done, size)))
    assert seen and seen[-1] == (path.stat().st_size, path.stat().st_size)
    assert [done for done, _ in seen] == sorted(done for done, _ in seen)
