"""Run a loaded scenario: simulate every system for every seed on the study's executor,
analyse each seed where it ran and combine the seeds into estimates with intervals and
exact values (orchestrator.study.evaluate), run each sweep by its kind
(orchestrator.study.kinds), then check the scenario's claims (orchestrator.study.claims).

A response study (analysis kind "response") instead simulates each system's response to
the road's event and checks its response claims (orchestrator.study.response).

Every task is the same computation wherever the executor runs it, and results are put
back in task order, so the numbers do not depend on the number of workers.
"""

from __future__ import annotations

from typing import Callable

from orchestrator.study import claims, response
from orchestrator.study.kinds import registry as kinds
from orchestrator.study.evaluate import combine_seeds
from orchestrator.study.execute import Executor
from orchestrator.study.results import StudyResult, SystemResult
from orchestrator.study.seeds import plot_variables, simulate_seed
from orchestrator.study.spec import Scenario, criteria_outputs
from orchestrator.study.verdicts import Finding

__all__ = ["run"]


def run(scenario: Scenario, executor: Executor | None = None,
        each_system: Callable[[list[SystemResult]], None] | None = None) -> StudyResult:
    """Simulate and analyse every system of the scenario, run its sweeps and check its claims.

    Parameters
    ----------
    executor : Executor, optional
        Where the tasks run and the sweep points are stored (default: in this process, in memory);
        in-process simulations show its Options.step_bar.
    each_system : callable, optional
        Called here with a system's results (one per end of the car) as soon as its seeds are
        combined, while the executor runs the other systems' (e.g. system_plots.Drawing).

    Raises
    ------
    SimulationError
        Naming the system and seed whose simulation failed (the first in task order).
    """
    executor = executor or Executor()
    with executor:  # its worker processes serve every task of the study, then stop
        if scenario.analysis.kind == "response":
            return _run_responses(scenario, executor)
        return _run_spectra(scenario, executor, each_system)


def _run_spectra(scenario: Scenario, executor: Executor, each_system) -> StudyResult:
    """Every system for every seed, the seeds combined; then the sweeps and the claims."""
    sim = scenario.simulation
    seed_scenario = scenario.without_sweeps()
    tasks, labels = [], []
    for spec in scenario.systems:
        for k, seed in enumerate(sim.seeds):
            record = [out for end in spec.ends for out in criteria_outputs(end).values()]
            if k == 0:  # only the first seed's time histories are kept
                record += (["road.front_height"] if scenario.timeseries else []) + plot_variables(spec)
            tasks.append((spec, k, seed_scenario, record, executor.options.step_bar if executor.in_process else None))
            labels.append(f"{spec.name}, seed {seed}")
    # each seed is analysed where it ran, in parallel; a system's seeds are combined here as soon as
    # they are all done, while the workers run the others'
    n, seeds, combined = len(sim.seeds), {}, {}

    def combine_when_done(k: int, seed: list) -> None:
        seeds[k] = seed
        i, spec = k // n, scenario.systems[k // n]
        if all(i * n + s in seeds for s in range(n)):
            combined[i] = [combine_seeds(spec.at(end), [seeds[i * n + s][j] for s in range(n)], scenario)
                           for j, end in enumerate(spec.ends)]
            if each_system:
                each_system(combined[i])

    executor.map(simulate_seed, tasks, labels, each=combine_when_done)
    results = [system for i in range(len(scenario.systems)) for system in combined[i]]
    sweeps = [kinds.of(spec).run(spec, scenario, executor) for spec in scenario.sweeps]
    result = StudyResult(scenario=scenario, systems=results, sweeps=sweeps)
    result.findings = [claims.compare(claim, result) for claim in scenario.claims]
    return result


def _run_responses(scenario: Scenario, executor: Executor) -> StudyResult:
    """Each system's response to the road's event, and the scenario's response claims checked."""
    responses = executor.map(response.simulate, [(spec, scenario) for spec in scenario.systems],
                             [spec.name for spec in scenario.systems])
    findings = [Finding(claim, *response.check(claim, responses)) for claim in scenario.claims]
    return StudyResult(scenario=scenario, systems=[], findings=findings, responses=responses)
