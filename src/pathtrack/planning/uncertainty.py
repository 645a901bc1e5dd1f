"""Uncertainty sets of the arm's inertial parameters, for robust minimum-time plans.

The real arm is not its model: its links may be heavier or lighter and it may
carry a payload. An :class:`UncertaintySet` is a box of such models, spanned by
the parameters that scale:

- ``mass_scale``: one factor on every body's mass and rotational inertia
  (:func:`~pathtrack.robot.with_scaled_masses`);
- ``payload``: a point mass [kg] at the tool frame, optionally offset in it
  (:func:`~pathtrack.robot.with_payload`);
- ``link_mass_scale``: optionally one more factor per body, i.e. per joint of
  the model (:func:`~pathtrack.robot.with_link_mass_scales`); body ``j`` is
  scaled by ``mass_scale * link_mass_scale[j]``.

**Why the vertices suffice.** On a fixed joint path the torque of joint ``k``
at node ``i`` is ``a u + b x + c``, linear in the inertial parameters of every
body (mass, first and second moments) and in the payload mass. Each of those
is a product of at most one factor per box coordinate, so for fixed
``(s, u, x)`` the torque is a *multilinear* function on the box: it is the
convex combination of its values at the box's vertices, with weights that do
not depend on ``s``, ``u`` or ``x``. A profile within the limits for every
vertex model is therefore within them for every model of the set, at the
nodes and (with the planner's interior margin applied per vertex) between them.

The planner (:class:`~pathtrack.planning.PlannerSettings` ``uncertainty=``)
enumerates the vertices, so their number is capped at :data:`MAX_VERTICES`: a
degenerate interval (``lo == hi``) counts once, any other twice.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from pathtrack.exceptions import ModelError, ShapeError
from pathtrack.robot.model import RobotModel
from pathtrack.robot.variants import with_link_mass_scales, with_payload, with_scaled_masses

__all__ = ["MAX_VERTICES", "ModelVariant", "UncertaintySet"]

#: Largest number of vertex models the robust planner enumerates.
MAX_VERTICES = 64


@dataclasses.dataclass(frozen=True)
class ModelVariant:
    """One model of an :class:`UncertaintySet`: the nominal model scaled and loaded.

    Attributes:
        mass_scale: Factor on every body's mass and rotational inertia, ``> 0`` [-].
        payload: Point mass at the tool frame, ``>= 0``, in [kg].
        payload_offset: Position of the payload in the tool frame, shape ``(3,)``, in [m].
        link_mass_scale: Optional extra factor per body (per joint of the model), [-].
    """

    mass_scale: float = 1.0
    payload: float = 0.0
    payload_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    link_mass_scale: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        mass, payload = float(self.mass_scale), float(self.payload)
        if not (math.isfinite(mass) and mass > 0):
            raise ModelError(f"ModelVariant.mass_scale must be positive and finite, got {mass}")
        if not (math.isfinite(payload) and payload >= 0):
            raise ModelError(f"ModelVariant.payload must be finite and >= 0 kg, got {payload}")
        object.__setattr__(self, "mass_scale", mass)
        object.__setattr__(self, "payload", payload)
        object.__setattr__(self, "payload_offset", _offset(self.payload_offset, "ModelVariant"))
        if self.link_mass_scale is not None:
            links = np.array(self.link_mass_scale, dtype=float)
            if links.ndim != 1 or links.size < 1 or not np.all(np.isfinite(links) & (links > 0)):
                raise ModelError(f"ModelVariant.link_mass_scale must be positive finite "
                                 f"factors, one per joint, got {self.link_mass_scale!r}")
            object.__setattr__(self, "link_mass_scale", tuple(float(f) for f in links))

    @property
    def label(self) -> str:
        """A short name, e.g. ``"mass x1.3, payload 0.3 kg"``, used in row names."""
        parts = [f"mass x{self.mass_scale:g}"]
        if self.payload > 0:
            parts.append(f"payload {self.payload:g} kg")
        if self.link_mass_scale is not None:
            parts.append("links x[" + ", ".join(f"{f:g}" for f in self.link_mass_scale) + "]")
        return ", ".join(parts)

    def build(self, robot: RobotModel) -> RobotModel:
        """Return this variant of ``robot`` (``robot`` itself if nothing changes).

        Per-link factors are applied first, then ``mass_scale``, then the
        payload (which is not scaled).

        Raises:
            ShapeError: If ``link_mass_scale`` does not have one entry per joint of ``robot``.
        """
        out = robot
        if self.link_mass_scale is not None and any(f != 1.0 for f in self.link_mass_scale):
            out = with_link_mass_scales(out, self.link_mass_scale)
        if self.mass_scale != 1.0:
            out = with_scaled_masses(out, self.mass_scale)
        if self.payload > 0:
            out = with_payload(out, self.payload, self.payload_offset)
        return out


@dataclasses.dataclass(frozen=True)
class UncertaintySet:
    """A box of arm models around the nominal one (see the module docstring).

    Attributes:
        mass_scale: Interval ``(lo, hi)`` of the factor on every body's mass and
            rotational inertia, ``0 < lo <= hi`` [-]; ``(1, 1)`` leaves the masses.
        payload: Interval ``(lo, hi)`` of a point mass at the tool frame,
            ``0 <= lo <= hi``, in [kg].
        payload_offset: Position of the payload in the tool frame, shape ``(3,)``, in [m].
        link_mass_scale: Optional intervals ``(lo, hi)`` of an extra factor per
            body, one per joint of the model (``robot.joint_names``), shape
            ``(n_joints, 2)``, ``0 < lo <= hi`` [-].

    Raises:
        ShapeError: An interval is not a pair, the offset not a 3-vector, or a
            value is not finite.
        ModelError: ``lo > hi``, a scale that is not positive, a negative
            payload, or more than :data:`MAX_VERTICES` vertices.

    Example:
        >>> heavier = UncertaintySet(mass_scale=(0.8, 1.3), payload=(0.0, 0.3))
        >>> heavier.n_vertices
        4
    """

    mass_scale: tuple[float, float] = (1.0, 1.0)
    payload: tuple[float, float] = (0.0, 0.0)
    payload_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    link_mass_scale: tuple[tuple[float, float], ...] | None = None

    def __post_init__(self) -> None:
        mass = _interval(self.mass_scale, "mass_scale", positive=True)
        payload = _interval(self.payload, "payload", positive=False)
        object.__setattr__(self, "mass_scale", mass)
        object.__setattr__(self, "payload", payload)
        object.__setattr__(self, "payload_offset", _offset(self.payload_offset, "UncertaintySet"))
        if self.link_mass_scale is not None:
            links = _link_intervals(self.link_mass_scale)
            object.__setattr__(self, "link_mass_scale", links)
        if self.n_vertices > MAX_VERTICES:
            raise ModelError(
                f"UncertaintySet has {self.n_vertices} vertex models "
                f"({self._count_description()}), more than the {MAX_VERTICES} the robust "
                "planner enumerates; make some intervals a single value (lo == hi) or "
                "replace per-link bounds by the common mass_scale interval"
            )

    # ---------------------------------------------------------------- vertices
    @property
    def n_vertices(self) -> int:
        """Number of vertex models: 2 per interval with ``lo < hi``, 1 per degenerate one."""
        return math.prod(len(values) for values in self._axes())

    def vertices(self) -> tuple[ModelVariant, ...]:
        """Return the vertex models, mass scale slowest, then payload, then links."""
        variants = []
        for combo in itertools.product(*self._axes()):
            mass, payload, *links = combo
            variants.append(ModelVariant(
                mass_scale=mass,
                payload=payload,
                payload_offset=self.payload_offset,
                link_mass_scale=tuple(links) if self.link_mass_scale is not None else None,
            ))
        return tuple(variants)

    def sample(self, rng: np.random.Generator) -> ModelVariant:
        """Return a model drawn uniformly from the box.

        Args:
            rng: The generator to draw from (seed it for a repeatable draw).
        """
        def draw(interval: tuple[float, float]) -> float:
            return float(rng.uniform(interval[0], interval[1]))

        links = None
        if self.link_mass_scale is not None:
            links = tuple(draw(interval) for interval in self.link_mass_scale)
        return ModelVariant(mass_scale=draw(self.mass_scale), payload=draw(self.payload),
                            payload_offset=self.payload_offset, link_mass_scale=links)

    def check(self, robot: RobotModel) -> None:
        """Check that the set fits ``robot``: one per-link interval per joint of the model.

        Raises:
            ModelError: If ``link_mass_scale`` has the wrong number of intervals.
        """
        if self.link_mass_scale is None:
            return
        names = robot.joint_names
        if len(self.link_mass_scale) != len(names):
            raise ModelError(
                f"UncertaintySet.link_mass_scale has {len(self.link_mass_scale)} intervals but "
                f"robot {robot.name!r} has {len(names)} joints (one body each): {names}; "
                "give one (lo, hi) per joint"
            )

    def to_dict(self) -> dict[str, Any]:
        """Return the set as JSON- and TOML-ready lists (the keys of ``[planner.uncertainty]``)."""
        out: dict[str, Any] = {
            "mass_scale": list(self.mass_scale),
            "payload": list(self.payload),
            "payload_offset": list(self.payload_offset),
        }
        if self.link_mass_scale is not None:
            out["link_mass_scale"] = [list(interval) for interval in self.link_mass_scale]
        return out

    # ----------------------------------------------------------------- helpers
    def _axes(self) -> list[tuple[float, ...]]:
        intervals = [self.mass_scale, self.payload, *(self.link_mass_scale or ())]
        return [(lo,) if lo == hi else (lo, hi) for lo, hi in intervals]

    def _count_description(self) -> str:
        axes = self._axes()
        links = axes[2:]
        varied = sum(len(values) == 2 for values in links)
        return (f"mass_scale {len(axes[0])} x payload {len(axes[1])} x 2^{varied} from "
                f"{varied} varying link intervals")


def _offset(value: object, owner: str) -> tuple[float, float, float]:
    """A payload offset as three finite floats [m] (in the tool frame), or ShapeError."""
    offset = np.array(value, dtype=float)
    if offset.shape != (3,) or not np.all(np.isfinite(offset)):
        raise ShapeError(f"{owner}.payload_offset must be a finite 3-vector [m] in the tool "
                         f"frame, got {value!r}")
    return tuple(float(v) for v in offset)  # type: ignore[return-value]


def _interval(value: npt.ArrayLike, name: str, *, positive: bool) -> tuple[float, float]:
    pair = np.array(value, dtype=float)
    if pair.shape != (2,) or not np.all(np.isfinite(pair)):
        raise ShapeError(f"UncertaintySet.{name} must be a finite pair (lo, hi), got {value!r}")
    lo, hi = float(pair[0]), float(pair[1])
    if lo > hi:
        raise ModelError(f"UncertaintySet.{name} needs lo <= hi, got ({lo:g}, {hi:g}); swap them")
    if positive and lo <= 0:
        raise ModelError(f"UncertaintySet.{name} scales must be > 0, got ({lo:g}, {hi:g})")
    if not positive and lo < 0:
        raise ModelError(f"UncertaintySet.{name} must be >= 0 kg, got ({lo:g}, {hi:g})")
    return lo, hi


def _link_intervals(value: Sequence[Sequence[float]]) -> tuple[tuple[float, float], ...]:
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"UncertaintySet.link_mass_scale must be one (lo, hi) pair per joint, "
                         f"got {value!r}") from exc
    if array.ndim != 2 or array.shape[1] != 2 or array.shape[0] < 1:
        raise ShapeError(f"UncertaintySet.link_mass_scale must have shape (n_joints, 2): one "
                         f"(lo, hi) pair per joint, got shape {array.shape}")
    return tuple(
        _interval(row, f"link_mass_scale[{j}]", positive=True) for j, row in enumerate(array)
    )
