"""The simulated plant and closed-loop rollouts (the paper's Section V set-up)."""

from pathtrack.robot.variants import with_link_errors, with_payload, with_scaled_masses
from pathtrack.sim.disturbances import (
    DEFAULT_FRICTION,
    DEFAULT_SMOOTHING,
    PAPER_FRICTION_PLANAR2,
    Disturbances,
    JointFriction,
    TorqueNoise,
    default_friction,
)
from pathtrack.sim.plant import DEFAULT_SUBSTEPS, SATURATION_RTOL, Plant
from pathtrack.sim.rollout import Rollout, simulate

__all__ = [
    "DEFAULT_FRICTION",
    "DEFAULT_SMOOTHING",
    "DEFAULT_SUBSTEPS",
    "PAPER_FRICTION_PLANAR2",
    "SATURATION_RTOL",
    "Disturbances",
    "JointFriction",
    "Plant",
    "Rollout",
    "TorqueNoise",
    "default_friction",
    "simulate",
    "with_link_errors",
    "with_payload",
    "with_scaled_masses",
]
