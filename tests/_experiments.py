"""Experiment-file text the tests share (the paper's case, tables to append to it), and the
shipped experiments planned once per grid size."""

import functools

#: The paper's case (planar2, the circle, the start): the base of the test experiment files.
PAPER_TOML = """
[robot]
name = "planar2"
[path]
type = "polar"
center = [0.4, 0.0]
radius = 0.1
[start]
q = [-0.5, 1.2]
"""


@functools.cache
def planned(name: str, grid_points: int):
    """``(experiment, dynamics, plan)`` of a shipped experiment on ``grid_points`` segments,
    planned once per session (plans are immutable)."""
    from pathtrack.dynamics import PathDynamics
    from pathtrack.experiment import load_experiment
    from pathtrack.planning.planner import MinTimePlanner, PlannerSettings

    experiment = load_experiment(name)
    dynamics = PathDynamics(experiment.robot, experiment.coords)
    plan = MinTimePlanner(dynamics, PlannerSettings(grid_points=grid_points)).plan(
        experiment.q_start)
    return experiment, dynamics, plan
