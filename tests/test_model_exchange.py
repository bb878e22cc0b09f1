"""Model Exchange against Co-Simulation: the same FMU archives, the same
physics, two interfaces (models/runtime/fmu_events.c).

The input treatment is the same on both sides: every input is held constant
over each 1 ms interval (zero-order hold), which Co-Simulation gets by setting
the inputs at each communication point, and fmpy's Model Exchange simulation
by an input table whose values step at duplicated time points (each an input
event, after which fmpy restarts CVode). Inputs interpolated linearly would
not be the same treatment: fmpy's CVode right-hand side does not apply inputs
at the solver's own times, only at its output and event points.

- Single FMUs (fmpy's simulate_fmu with fmi_type="ModelExchange" and CVode)
  against a Co-Simulation run of the same FMU with the same held inputs: the
  cars, the road, the linear controllers and the switching controllers alone
  (Karnopp, ClippedOptimal, Adaptive, HalfCarLimitedState, each made to switch)
  within 1e-4 of each output's rms; the valve cars within 1 % in ACC, DTL and SWS.
- The semi-active car in closed loop with each controller (Karnopp,
  ClippedOptimal, Adaptive) on a condB-like road: both FMUs as Model Exchange
  instances, the car's states integrated by fmpy's CVode between the 1 ms
  points where the controller is sampled (as the Co-Simulation master does),
  the valve's acceptances as time events; against the Co-Simulation loop,
  within 1 % in ACC, DTL and SWS.
"""

from __future__ import annotations

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Model, FMU2Slave
from fmpy.sundials import CVodeSolver

from conftest import fmu_path
from orchestrator.analysis.criteria import criteria

STEP = 1e-3          # the hold interval of every input and the communication step
DURATION = 4.0       # s: every test a few seconds
RTOL = 1e-10         # CVode's relative (and, with unit nominals, absolute) tolerance
LINEAR_RTOL = 1e-4   # of each output's rms
CRITERIA_RTOL = 0.01
# condB's road (scenarios/condB.toml): single slope G = 1e-7, p = 3, n_co = 0.005 at 22.35 m/s
ROAD = {"G": 1e-7, "p": 3.0, "n_co": 0.005, "V": 22.35, "seed": 1}
VALVE = {"Ks": 22000.0, "T_valve": 0.01, "T_threshold": 0.01}
TIME = np.arange(int(round(DURATION / STEP)) + 1) * STEP


# ---------------------------------------------------------------- inputs and runs

@pytest.fixture(scope="module")
def road() -> dict[str, np.ndarray]:
    """condB's road at both wheels, sampled every STEP (Road's own Co-Simulation)."""
    rec = simulate_fmu(str(fmu_path("Road")), stop_time=DURATION, output_interval=STEP, start_values=ROAD)
    assert len(rec) == len(TIME)
    return {name: rec[name] for name in ("front_height", "front_velocity", "rear_height", "rear_velocity")}


def held_table(inputs: dict[str, np.ndarray]) -> np.ndarray:
    """fmpy's input table holding inputs[name][k] over [TIME[k], TIME[k+1]): each inner time point twice."""
    table = np.zeros(2 * len(TIME) - 1, dtype=[("time", float)] + [(name, float) for name in inputs])
    table["time"] = np.repeat(TIME, 2)[1:]
    for name, values in inputs.items():
        table[name] = np.repeat(values, 2)[:-1]
    return table


def real_outputs(model: str) -> list[str]:
    return [v.name for v in read_model_description(str(fmu_path(model))).modelVariables
            if v.causality == "output" and v.type == "Real"]


def _set_values(fmu, md, values: dict) -> None:
    by_name = {v.name: v for v in md.modelVariables}
    for name, value in values.items():
        v = by_name[name]
        if v.type == "Real":
            fmu.setReal([v.valueReference], [float(value)])
        else:
            fmu.setInteger([v.valueReference], [int(value)])


def vrs(md, names) -> list[int]:
    by_name = {v.name: v for v in md.modelVariables}
    return [by_name[n].valueReference for n in names]


def co_simulation(model: str, inputs: dict[str, np.ndarray], outputs: list[str],
                  parameters: dict | None = None) -> dict[str, np.ndarray]:
    """The FMU as Co-Simulation: inputs set at each communication point, outputs read there."""
    path = str(fmu_path(model))
    md = read_model_description(path)
    slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName="cs")
    slave.instantiate()
    slave.setupExperiment(startTime=0.0, stopTime=DURATION)
    _set_values(slave, md, parameters or {})
    in_vr, out_vr = vrs(md, inputs), vrs(md, outputs)
    held = np.array([inputs[n] for n in inputs]).T if inputs else None
    if inputs:
        slave.setReal(in_vr, list(held[0]))
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    rows = np.zeros((len(TIME), len(outputs)))
    for k, t in enumerate(TIME):
        if inputs:
            slave.setReal(in_vr, list(held[k]))
        rows[k] = slave.getReal(out_vr)
        if k + 1 < len(TIME):
            slave.doStep(t, STEP)
    slave.terminate()
    slave.freeInstance()
    return {name: rows[:, j] for j, name in enumerate(outputs)}


def model_exchange(model: str, inputs: dict[str, np.ndarray], outputs: list[str],
                   parameters: dict | None = None) -> dict[str, np.ndarray]:
    """The FMU as Model Exchange in fmpy's simulate_fmu with CVode, the inputs held over each interval."""
    rec = simulate_fmu(str(fmu_path(model)), fmi_type="ModelExchange", solver="CVode", relative_tolerance=RTOL,
                       stop_time=DURATION, output_interval=STEP, input=held_table(inputs) if inputs else None,
                       start_values=parameters or {}, output=outputs, record_events=False)
    assert len(rec) == len(TIME) and np.allclose(rec["time"], TIME, rtol=0, atol=1e-9)
    return {name: rec[name] for name in outputs}


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def worst_relative_difference(me: dict, cs: dict) -> tuple[str, float]:
    """The output whose largest |ME - CS| is the largest fraction of its rms (an output that is
    zero throughout must be zero in both)."""
    worst = ("", 0.0)
    for name in cs:
        scale = rms(cs[name])
        diff = float(np.max(np.abs(me[name] - cs[name])))
        rel = diff / scale if scale > 0 else (0.0 if diff == 0 else np.inf)
        if rel >= worst[1]:
            worst = (name, rel)
    return worst


def quarter_car_road(road) -> dict:
    return {"road_height": road["front_height"], "road_velocity": road["front_velocity"]}


def half_car_road(road) -> dict:
    return {"front_road_height": road["front_height"], "front_road_velocity": road["front_velocity"],
            "rear_road_height": road["rear_height"], "rear_road_velocity": road["rear_velocity"]}


def smooth(amplitude: float, frequency: float, phase: float = 0.0) -> np.ndarray:
    return amplitude * np.sin(2 * np.pi * frequency * TIME + phase)


# ---------------------------------------------------------------- single FMUs, linear

LINEAR_CASES = {
    "QuarterCarPassive": (quarter_car_road, {}),
    "QuarterCarPassive-asymmetric": (quarter_car_road, {"damper": 2, "Cs_compression": 900.0, "Cs_rebound": 2100.0}),
    "QuarterCarActive": (lambda r: {**quarter_car_road(r), "force_demand": smooth(300.0, 1.3)}, {}),
    "QuarterCarActive-lag": (lambda r: {**quarter_car_road(r), "force_demand": smooth(300.0, 1.3)},
                             {"T_actuator": 0.02}),
    "HalfCarPassive": (half_car_road, {}),
    "HalfCarActive": (lambda r: {**half_car_road(r), "front_force_demand": smooth(200.0, 1.1),
                                 "rear_force_demand": smooth(150.0, 1.7, 0.5)}, {}),
    "Road": (lambda r: {}, ROAD),
    "Road-step": (lambda r: {}, {"source": 5, "step_height": 0.05, "step_time": 1.23456, "V": 22.35}),
    # the switching controllers alone, fed signals that make them switch (their outputs at the sample
    # points are the same functions of the same held inputs and memory in both interfaces)
    "Karnopp": (lambda r: {"wheel_velocity": smooth(0.3, 5.0), "body_velocity": smooth(0.1, 1.2)},
                {"C_hard": 1500.0, "C_soft": 450.0}),
    "ClippedOptimal": (lambda r: {"suspension_deflection": smooth(0.01, 1.0), "wheel_velocity": smooth(0.3, 5.0),
                                  "body_velocity": smooth(0.1, 1.2)},
                       {"K_deflection": 8659.0, "K_wheel_velocity": -147.0, "K_body_velocity": 1536.0}),
    "Adaptive": (lambda r: {"suspension_deflection": smooth(0.08, 0.9) * smooth(1.0, 0.13)}, {"V": 22.35}),
    "HalfCarLimitedState": (lambda r: {"front_suspension_deflection": smooth(0.01, 1.0),
                                       "rear_suspension_deflection": smooth(0.01, 1.3, 1.0),
                                       "front_wheel_velocity": smooth(0.3, 5.0), "front_body_velocity": smooth(0.1, 1.2),
                                       "rear_wheel_velocity": smooth(0.3, 4.0, 2.0),
                                       "rear_body_velocity": smooth(0.1, 1.1, 0.3)},
                            {"Kf_front_deflection": 5000.0, "Kf_front_body_velocity": 1500.0,
                             "Kr_rear_deflection": 5000.0, "Kr_rear_body_velocity": 1500.0}),
    "StateFeedback": (lambda r: {"suspension_deflection": smooth(0.01, 1.0), "body_road_displacement": smooth(0.02, 0.7),
                                 "road_height": r["front_height"], "wheel_velocity": smooth(0.3, 5.0),
                                 "body_velocity": smooth(0.1, 1.2)},
                      {"K_deflection": -7239.39, "K_wheel_velocity": -444.433, "K_body_velocity": 2355.64}),
}


@pytest.mark.parametrize("case", sorted(LINEAR_CASES))
def test_linear_fmu_as_model_exchange_matches_co_simulation(case, road):
    model = case.split("-")[0]
    make_inputs, parameters = LINEAR_CASES[case]
    inputs, outputs = make_inputs(road), real_outputs(model)
    cs = co_simulation(model, inputs, outputs, parameters)
    me = model_exchange(model, inputs, outputs, parameters)
    name, worst = worst_relative_difference(me, cs)
    print(f"\n{case}: largest |ME - CS| / rms = {worst:.2e} ({name})")
    assert worst <= LINEAR_RTOL, (case, name, worst)
    assert max(rms(cs[n]) for n in outputs) > 0  # a real response, not zeros
    if model in SWITCHING:  # and the switch happened
        assert len(np.unique(cs[SWITCHING[model]])) > 1, case


SWITCHING = {"Karnopp": "damping_demand", "ClippedOptimal": "damping_demand", "Adaptive": "damping_demand",
             "HalfCarLimitedState": "front_damping_demand"}


def test_the_road_step_is_a_time_event():
    """A step between two output points is met exactly: fmpy stops at the time event."""
    path = str(fmu_path("Road"))
    start = {"source": 5, "step_height": 0.05, "step_time": 0.12345, "V": 20.0, "wheelbase": 2.0}
    rec = simulate_fmu(path, fmi_type="ModelExchange", stop_time=0.5, output_interval=0.1, start_values=start,
                       output=["front_height", "rear_height"], record_events=True)
    front_at = rec["time"][np.argmax(rec["front_height"] > 0)]
    rear_at = rec["time"][np.argmax(rec["rear_height"] > 0)]
    assert front_at == pytest.approx(0.12345, abs=1e-12)
    assert rear_at == pytest.approx(0.12345 + 2.0 / 20.0, abs=1e-12)


# ---------------------------------------------------------------- single FMUs with a valve

def car_criteria(body_acceleration, tyre_load, deflection) -> np.ndarray:
    return np.array(criteria(body_acceleration, tyre_load, deflection, fs=1.0 / STEP))


def switching_demand(low: float, high: float, seed: int = 3) -> np.ndarray:
    """A switchable damper's demand: low or high, switching at random intervals of 5-60 ms."""
    rng = np.random.default_rng(seed)
    demand, k, level = np.empty(len(TIME)), 0, high
    while k < len(TIME):
        n = int(rng.integers(5, 61))
        demand[k:k + n] = level
        level = low if level == high else high
        k += n
    return demand


VALVE_CASES = {
    "QuarterCarSemiActive": (lambda r: {**quarter_car_road(r), "damping_demand": switching_demand(450.0, 1500.0)},
                             ("body_acceleration", "tyre_load", "suspension_deflection")),
    "QuarterCarSemiActive-no-lag": (lambda r: {**quarter_car_road(r), "damping_demand": switching_demand(450.0, 1500.0)},
                                    ("body_acceleration", "tyre_load", "suspension_deflection")),
    "HalfCarSemiActive": (lambda r: {**half_car_road(r), "front_damping_demand": switching_demand(450.0, 1500.0, 4),
                                     "rear_damping_demand": switching_demand(500.0, 1800.0, 5)},
                          ("front_body_acceleration", "front_tyre_load", "front_suspension_deflection")),
}


@pytest.mark.parametrize("case", sorted(VALVE_CASES))
def test_valve_car_as_model_exchange_matches_co_simulation(case, road):
    model = case.split("-")[0]
    make_inputs, (acc_name, load_name, deflection_name) = VALVE_CASES[case]
    parameters = dict(VALVE, T_valve=0.0) if case.endswith("no-lag") else dict(VALVE)
    if model.startswith("HalfCar"):
        parameters.pop("Ks")
    inputs, outputs = make_inputs(road), real_outputs(model)
    cs = co_simulation(model, inputs, outputs, parameters)
    me = model_exchange(model, inputs, outputs, parameters)
    expected = car_criteria(cs[acc_name], cs[load_name], cs[deflection_name])
    got = car_criteria(me[acc_name], me[load_name], me[deflection_name])
    rel = np.abs(got / expected - 1.0)
    print(f"\n{case}: ACC, DTL, SWS ME/CS - 1 = {', '.join(f'{r:.2e}' for r in rel)}")
    assert np.all(rel <= CRITERIA_RTOL), (case, expected, got)
    # the valve switched: a demand was accepted late, so the check above saw the threshold delay
    assert np.ptp(cs["accepted_demand" if model.startswith("Quarter") else "front_accepted_demand"]) > 0


# ---------------------------------------------------------------- closed loop

CONTROLLERS = {
    "Karnopp": {"C_hard": 1500.0, "C_soft": 450.0},
    "ClippedOptimal": {"K_deflection": 8659.0, "K_wheel_velocity": -147.0, "K_body_velocity": 1536.0},
    "Adaptive": {"C_soft": 1000.0, "C_intermediate": 1500.0, "C_hard": 2000.0, "V": 22.35},
}
CAR = {"ClippedOptimal": {"Ks": 22000.0, "C_min": 300.0, "C_max": 2500.0, "T_valve": 0.01, "T_threshold": 0.0}}
SENSED = ("suspension_deflection", "wheel_velocity", "body_velocity")
RECORDED = ("body_acceleration", "tyre_load", "suspension_deflection")


def controller_inputs(model: str) -> list[str]:
    md = read_model_description(str(fmu_path(model)))
    return [v.name for v in md.modelVariables if v.causality == "input"]


def closed_loop_co_simulation(controller: str, road) -> dict[str, np.ndarray]:
    """Car and controller as Co-Simulation, the controller's demand passed at each step (Gauss-Seidel)."""
    fmus = {}
    for role, model, parameters in (("car", "QuarterCarSemiActive", CAR.get(controller, VALVE)),
                                    ("ctrl", controller, CONTROLLERS[controller])):
        path = str(fmu_path(model))
        md = read_model_description(path)
        s = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=model, instanceName=role)
        s.instantiate()
        s.setupExperiment(startTime=0.0, stopTime=DURATION)
        _set_values(s, md, parameters)
        fmus[role] = (s, md)
    (car, car_md), (ctrl, ctrl_md) = fmus["car"], fmus["ctrl"]
    sensed = controller_inputs(controller)
    road_vr, out_vr = vrs(car_md, ["road_height", "road_velocity"]), vrs(car_md, RECORDED)
    sense_vr, ctrl_in_vr = vrs(car_md, sensed), vrs(ctrl_md, sensed)
    demand_out, demand_in = vrs(ctrl_md, ["damping_demand"]), vrs(car_md, ["damping_demand"])
    for s, _ in fmus.values():
        s.enterInitializationMode()
    car.setReal(road_vr, [road["front_height"][0], road["front_velocity"][0]])
    for s, _ in fmus.values():
        s.exitInitializationMode()
    rows = np.zeros((len(TIME), len(RECORDED)))
    for k, t in enumerate(TIME):
        car.setReal(road_vr, [road["front_height"][k], road["front_velocity"][k]])
        ctrl.setReal(ctrl_in_vr, car.getReal(sense_vr))
        car.setReal(demand_in, ctrl.getReal(demand_out))
        rows[k] = car.getReal(out_vr)
        if k + 1 < len(TIME):
            ctrl.doStep(t, STEP)
            car.doStep(t, STEP)
    for s, _ in fmus.values():
        s.terminate()
        s.freeInstance()
    return {name: rows[:, j] for j, name in enumerate(RECORDED)}


class _NoInput:
    """fmpy's CVodeSolver applies an input object at its root-finding points; the loop sets inputs itself."""
    def apply(self, time, continuous=True, discrete=True, after_event=False):
        pass


def _model_exchange_instance(model: str, role: str, parameters: dict):
    path = str(fmu_path(model))
    md = read_model_description(path)
    fmu = FMU2Model(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.modelExchange.modelIdentifier,
                    instanceName=role)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0, stopTime=DURATION)
    _set_values(fmu, md, parameters)
    return fmu, md


def _event_iteration(fmu) -> tuple[bool, float]:
    """fmi2NewDiscreteStates until converged: (states changed, next time event or inf)."""
    changed, needed, next_time = False, True, np.inf
    while needed:
        needed, terminate, _, values_changed, defined, t_next = fmu.newDiscreteStates()
        assert not terminate
        changed |= bool(values_changed)
        next_time = t_next if defined else np.inf
    return changed, next_time


def closed_loop_model_exchange(controller: str, road) -> dict[str, np.ndarray]:
    """Car and controller as Model Exchange: at each sample point an event in both (inputs set,
    discrete states updated, the controller's demand passed on), the car's states integrated by
    fmpy's CVode in between, stopping at the car's time events (the valve accepting a demand) and
    at the step events that fmi2CompletedIntegratorStep asks for."""
    car, car_md = _model_exchange_instance("QuarterCarSemiActive", "car", CAR.get(controller, VALVE))
    ctrl, ctrl_md = _model_exchange_instance(controller, "ctrl", CONTROLLERS[controller])
    sensed = controller_inputs(controller)
    road_vr, out_vr = vrs(car_md, ["road_height", "road_velocity"]), vrs(car_md, RECORDED)
    sense_vr, ctrl_in_vr = vrs(car_md, sensed), vrs(ctrl_md, sensed)
    demand_out, demand_in = vrs(ctrl_md, ["damping_demand"]), vrs(car_md, ["damping_demand"])
    nx = car_md.numberOfContinuousStates
    for fmu in (car, ctrl):
        fmu.enterInitializationMode()
    car.setReal(road_vr, [road["front_height"][0], road["front_velocity"][0]])
    for fmu in (car, ctrl):
        fmu.exitInitializationMode()
    solver = CVodeSolver(set_time=car.setTime, startTime=0.0, maxStep=STEP, relativeTolerance=RTOL, nx=nx, nz=0,
                         get_x=car.getContinuousStates, set_x=car.setContinuousStates, get_dx=car.getDerivatives,
                         get_z=car.getEventIndicators, get_nominals=car.getNominalsOfContinuousStates,
                         input=_NoInput())
    rows = np.zeros((len(TIME), len(RECORDED)))
    in_event_mode = True  # fmi2ExitInitializationMode leaves both in Event Mode
    for k, t in enumerate(TIME):
        if not in_event_mode:
            car.enterEventMode()
            ctrl.enterEventMode()
        car.setTime(t)
        ctrl.setTime(t)
        car.setReal(road_vr, [road["front_height"][k], road["front_velocity"][k]])
        ctrl.setReal(ctrl_in_vr, car.getReal(sense_vr))
        _event_iteration(ctrl)
        car.setReal(demand_in, ctrl.getReal(demand_out))
        _, next_time = _event_iteration(car)
        rows[k] = car.getReal(out_vr)
        ctrl.enterContinuousTimeMode()
        car.enterContinuousTimeMode()
        in_event_mode = False
        if k + 1 == len(TIME):
            break
        solver.reset(t)
        now, end = t, TIME[k + 1]
        while now < end - 1e-12:
            target = min(end, next_time)
            _, _, now = solver.step(now, target)
            car.setTime(now)
            step_event, _ = car.completedIntegratorStep()
            if (step_event or abs(now - next_time) < 1e-12) and now < end - 1e-12:
                car.enterEventMode()
                _, next_time = _event_iteration(car)
                car.enterContinuousTimeMode()
                solver.reset(now)
    for fmu in (car, ctrl):
        fmu.terminate()
        fmu.freeInstance()
    return {name: rows[:, j] for j, name in enumerate(RECORDED)}


@pytest.mark.parametrize("controller", sorted(CONTROLLERS))
def test_controller_and_valve_car_in_closed_loop_as_model_exchange(controller, road):
    cs = closed_loop_co_simulation(controller, road)
    me = closed_loop_model_exchange(controller, road)
    expected = car_criteria(*(cs[n] for n in RECORDED))
    got = car_criteria(*(me[n] for n in RECORDED))
    rel = np.abs(got / expected - 1.0)
    print(f"\n{controller} + QuarterCarSemiActive: ACC, DTL, SWS ME/CS - 1 = {', '.join(f'{r:.2e}' for r in rel)}")
    assert np.all(rel <= CRITERIA_RTOL), (controller, expected, got)


# ---------------------------------------------------------------- wrong calls

def _raw(fmu, name, *argtypes):
    """An fmi2 function of the binary with its status code returned, not raised (fmpy raises)."""
    import ctypes
    function = getattr(fmu.dll, name)
    function.argtypes = [ctypes.c_void_p, *argtypes]
    function.restype = ctypes.c_int
    return lambda *args: function(fmu.component, *args)


@pytest.fixture
def logged_instance():
    """A QuarterCarSemiActive Model Exchange instance whose log lines are kept."""
    from fmpy import calloc, free
    from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
                           fmi2CallbackLoggerTYPE)
    messages = []

    def logger(env, name, status, category, message):
        messages.append((status, message.decode()))

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(logger)
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    path = str(fmu_path("QuarterCarSemiActive"))
    md = read_model_description(path)
    fmu = FMU2Model(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.modelExchange.modelIdentifier,
                    instanceName="wrong")
    fmu.instantiate(callbacks=callbacks)
    yield fmu, md, messages
    fmu.freeInstance()


def _into_continuous_time(fmu):
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.newDiscreteStates()
    fmu.enterContinuousTimeMode()


def test_wrong_model_exchange_calls_are_refused_with_a_log_line(logged_instance):
    import ctypes
    fmu, md, messages = logged_instance
    nx = md.numberOfContinuousStates
    buffer = (ctypes.c_double * (nx + 1))()
    flags = (ctypes.c_int * 2)()
    size = ctypes.c_size_t
    wrong = [  # (how to get there, the call, what its log line must name)
        ("instantiated", lambda: _raw(fmu, "fmi2SetContinuousStates", ctypes.c_void_p, size)(buffer, nx),
         "not allowed in state Instantiated"),
        ("instantiated", lambda: _raw(fmu, "fmi2GetDerivatives", ctypes.c_void_p, size)(buffer, nx),
         "not allowed in state Instantiated"),
        ("event", lambda: _raw(fmu, "fmi2SetContinuousStates", ctypes.c_void_p, size)(buffer, nx),
         "not allowed in state EventMode"),
        ("event", lambda: _raw(fmu, "fmi2CompletedIntegratorStep", ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p)(
            1, ctypes.byref(flags, 0), ctypes.byref(flags, 4)), "not allowed in state EventMode"),
        ("continuous", lambda: _raw(fmu, "fmi2NewDiscreteStates", ctypes.c_void_p)(None),
         "not allowed in state ContinuousTimeMode"),
        ("continuous", lambda: _raw(fmu, "fmi2GetDerivatives", ctypes.c_void_p, size)(buffer, nx + 1),
         f"nx = {nx + 1}, but this model has {nx}"),
        ("continuous", lambda: _raw(fmu, "fmi2SetContinuousStates", ctypes.c_void_p, size)(buffer, nx - 1),
         f"nx = {nx - 1}, but this model has {nx}"),
        ("continuous", lambda: _raw(fmu, "fmi2GetContinuousStates", ctypes.c_void_p, size)(None, nx),
         "must not be NULL"),
        ("continuous", lambda: _raw(fmu, "fmi2GetEventIndicators", ctypes.c_void_p, size)(buffer, 1),
         "ni = 1, but this model has 0"),
        ("continuous", lambda: _raw(fmu, "fmi2CompletedIntegratorStep", ctypes.c_int, ctypes.c_void_p,
                                    ctypes.c_void_p)(1, None, None), "must not be NULL"),
        ("event", lambda: _raw(fmu, "fmi2NewDiscreteStates", ctypes.c_void_p)(None), "must not be NULL"),
        ("continuous", lambda: _raw(fmu, "fmi2DoStep", ctypes.c_double, ctypes.c_double, ctypes.c_int)(0.0, 1e-3, 1),
         "is a Co-Simulation function"),
        ("instantiated", lambda: _raw(fmu, "fmi2SetTime", ctypes.c_double)(0.5), "not allowed in state Instantiated"),
    ]
    for where, call, expected in wrong:
        fmu.reset()
        if where in ("event", "continuous"):
            fmu.enterInitializationMode()
            fmu.exitInitializationMode()
            if where == "continuous":
                fmu.newDiscreteStates()
                fmu.enterContinuousTimeMode()
        del messages[:]
        assert call() == 3, (where, expected)  # fmi2Error
        assert any(status == 3 and expected in text for status, text in messages), (where, expected, messages)
    # and a legal sequence still works after a reset
    fmu.reset()
    _into_continuous_time(fmu)
    assert _raw(fmu, "fmi2GetDerivatives", ctypes.c_void_p, size)(buffer, nx) == 0
    assert np.all(np.isfinite(buffer[:nx]))


# ---------------------------------------------------------------- the valve's events, one by one

def test_valve_demand_is_a_step_event_and_its_acceptance_a_time_event():
    """A demand set in Continuous-Time Mode: the next completed step asks for an event (the valve
    sees it there), the event announces the acceptance T_threshold later as a time event, and at
    that event the coefficient state (T_valve = 0) jumps to the accepted demand."""
    car, md = _model_exchange_instance("QuarterCarSemiActive", "events", {"T_threshold": 0.01, "T_valve": 0.0})
    demand, accepted = vrs(md, ["damping_demand"]), vrs(md, ["accepted_demand"])
    car.enterInitializationMode()
    car.exitInitializationMode()
    assert _event_iteration(car) == (False, np.inf)  # the start demand is in force: nothing pending
    car.enterContinuousTimeMode()
    car.setTime(0.1)
    assert not car.completedIntegratorStep()[0]  # nothing changed: no event
    car.setReal(demand, [2500.0])
    assert car.completedIntegratorStep()[0]  # a step event: the valve must see the new demand
    car.enterEventMode()
    changed, next_time = _event_iteration(car)
    assert not changed and next_time == pytest.approx(0.11, abs=1e-12)
    car.enterContinuousTimeMode()
    car.setTime(0.105)
    assert not car.completedIntegratorStep()[0]  # pending: nothing to do before the time event
    assert car.getReal(accepted) == [1500.0]
    car.setTime(next_time)
    car.enterEventMode()
    changed, next_time = _event_iteration(car)
    assert changed and next_time == np.inf  # the coefficient state jumped; nothing more pending
    assert car.getReal(accepted) == [2500.0]
    assert car.getReal(vrs(md, ["coefficient"])) == [2500.0]  # the state, through its generated variable
    car.terminate()
    car.freeInstance()
