"""Linear path constraints on ``(u, x) = (sdd, sd**2)`` at the nodes of a grid.

Along a fixed path ``q(s)`` every joint torque, joint velocity or joint
acceleration limit of the paper's eq (13) becomes, at each grid node ``s_i``,

.. math::
    \\mathrm{lower}_{ik} \\le a_{ik} u + b_{ik} x \\le \\mathrm{upper}_{ik},
    \\qquad u = \\ddot s, \\quad x = \\dot s^2,

with the velocity-independent term ``c`` (gravity, dry friction) already moved
into the bounds: ``lower = tau_min - c``, ``upper = tau_max - c``. A
:class:`PathInequalities` holds these arrays for all nodes and rows; the
planner in :mod:`pathtrack.planning.topp` consumes them and never sees a robot.

Units: ``s`` is in the path's own unit [L] (arc length [m] or an angle [rad]);
``u`` is in [L/s^2] and ``x`` in [L^2/s^2]; the unit of a row is the unit of its
bounds (e.g. [N m] for a torque row).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from pathtrack.arrays import FloatArray, frozen
from pathtrack.exceptions import ShapeError

__all__ = ["PathInequalities"]


@dataclasses.dataclass(frozen=True, eq=False)
class PathInequalities:
    """Per-node linear bounds ``lower <= coef_u * u + coef_x * x <= upper``.

    All four arrays have shape ``(N+1, k)``: one row per grid node, one column
    per constraint ("row" below means a constraint column, e.g. one joint's
    torque). Bounds may be infinite (a one-sided row); coefficients must be
    finite. A row whose ``coef_u`` is zero at a node bounds ``x`` only there
    (the paper's note after eq (22)).

    Attributes:
        coef_u: Coefficient of ``u = sdd``, shape ``(N+1, k)`` (e.g. ``M q'`` in
            [N m s^2 / L]).
        coef_x: Coefficient of ``x = sd**2``, shape ``(N+1, k)`` (e.g.
            ``M q'' + C(q, q') q'``).
        lower: Lower bounds, shape ``(N+1, k)``; ``-inf`` allowed.
        upper: Upper bounds, shape ``(N+1, k)``; ``+inf`` allowed.
        names: Optional row names (e.g. joint names), length ``k``, used in
            error messages; ``None`` gives ``"row 0"``, ``"row 1"``, ...

    Raises:
        ShapeError: On a wrong shape, a non-finite coefficient, a NaN bound,
            ``lower > upper``, ``lower == +inf``, ``upper == -inf`` or a name
            list of the wrong length.

    Example:
        >>> ineq = PathInequalities.from_affine(a, b, c, tau_min, tau_max, names=joints)
    """

    coef_u: FloatArray
    coef_x: FloatArray
    lower: FloatArray
    upper: FloatArray
    names: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        arrays = {}
        shape = None
        for field in ("coef_u", "coef_x", "lower", "upper"):
            value = np.array(getattr(self, field), dtype=float)
            if value.ndim != 2:
                raise ShapeError(
                    f"PathInequalities.{field} must be 2-D with shape (N+1, k), "
                    f"got shape {value.shape}"
                )
            if shape is None:
                shape = value.shape
            elif value.shape != shape:
                raise ShapeError(
                    f"PathInequalities.{field} has shape {value.shape}, expected {shape} "
                    "like coef_u"
                )
            arrays[field] = value
        assert shape is not None
        if shape[0] < 2:
            raise ShapeError(f"PathInequalities needs at least 2 nodes, got shape {shape}")
        for field in ("coef_u", "coef_x"):
            bad = ~np.isfinite(arrays[field])
            if bad.any():
                i, k = np.argwhere(bad)[0]
                raise ShapeError(
                    f"PathInequalities.{field} must be finite, got {arrays[field][i, k]} "
                    f"at node {i}, row {k}"
                )
        lower, upper = arrays["lower"], arrays["upper"]
        for field, bad, what in (
            ("lower", np.isnan(lower), "NaN"),
            ("upper", np.isnan(upper), "NaN"),
            ("lower", lower == np.inf, "+inf (no value satisfies it)"),
            ("upper", upper == -np.inf, "-inf (no value satisfies it)"),
            ("lower", lower > upper, "greater than upper"),
        ):
            if bad.any():
                i, k = np.argwhere(bad)[0]
                raise ShapeError(
                    f"PathInequalities.{field} is {what} at node {i}, row {k}: "
                    f"lower = {lower[i, k]}, upper = {upper[i, k]}"
                )
        for field, value in arrays.items():
            object.__setattr__(self, field, frozen(value))
        if self.names is not None:
            names = tuple(str(n) for n in self.names)
            if len(names) != shape[1]:
                raise ShapeError(
                    f"PathInequalities.names has {len(names)} entries, expected {shape[1]} "
                    f"(one per row): {list(names)}"
                )
            object.__setattr__(self, "names", names)

    # ------------------------------------------------------------------ sizes
    @property
    def n_nodes(self) -> int:
        """Number of grid nodes ``N+1``."""
        return self.coef_u.shape[0]

    @property
    def n_rows(self) -> int:
        """Number of constraint rows ``k``."""
        return self.coef_u.shape[1]

    @property
    def row_names(self) -> tuple[str, ...]:
        """Names of the rows (the given names, or ``"row 0"``, ``"row 1"``, ...)."""
        if self.names is not None:
            return self.names
        return tuple(f"row {k}" for k in range(self.n_rows))

    def __repr__(self) -> str:
        return f"PathInequalities(nodes={self.n_nodes}, rows={list(self.row_names)})"

    # ----------------------------------------------------------- constructors
    @classmethod
    def from_affine(
        cls,
        coef_u: npt.ArrayLike,
        coef_x: npt.ArrayLike,
        const: npt.ArrayLike,
        lower: npt.ArrayLike,
        upper: npt.ArrayLike,
        names: Sequence[str] | None = None,
    ) -> PathInequalities:
        """Build ``lower <= coef_u u + coef_x x + const <= upper`` (eq 13 form).

        The constant is moved into the bounds. ``const``, ``lower`` and
        ``upper`` broadcast against ``(N+1, k)``: pass ``tau_max`` of shape
        ``(k,)`` for limits that do not depend on ``s``.

        Args:
            coef_u: ``a = M q'``, shape ``(N+1, k)``.
            coef_x: ``b = M q'' + C(q, q') q'``, shape ``(N+1, k)``.
            const: ``c = g`` (plus dry friction), broadcastable to ``(N+1, k)``.
            lower: Lower limits (e.g. ``tau_min``), broadcastable to ``(N+1, k)``.
            upper: Upper limits (e.g. ``tau_max``), broadcastable to ``(N+1, k)``.
            names: Optional row names, length ``k``.

        Returns:
            The inequalities with ``lower - const <= a u + b x <= upper - const``.
        """
        a = np.array(coef_u, dtype=float)
        if a.ndim != 2:
            raise ShapeError(f"coef_u must have shape (N+1, k), got shape {a.shape}")
        try:
            c = np.broadcast_to(np.asarray(const, dtype=float), a.shape)
            lo = np.broadcast_to(np.asarray(lower, dtype=float), a.shape)
            hi = np.broadcast_to(np.asarray(upper, dtype=float), a.shape)
        except ValueError as exc:
            raise ShapeError(
                f"const, lower and upper must broadcast to coef_u's shape {a.shape}"
            ) from exc
        if not np.all(np.isfinite(c)):
            raise ShapeError("const must be finite")
        return cls(a, coef_x, lo - c, hi - c, None if names is None else tuple(names))

    @classmethod
    def velocity_rows(
        cls,
        dq_ds: npt.ArrayLike,
        v_max: npt.ArrayLike,
        names: Sequence[str] | None = None,
    ) -> PathInequalities:
        """Build joint velocity limits ``|q'_j sd| <= v_max_j`` as rows ``q'^2 x <= v_max^2``.

        Args:
            dq_ds: Path tangent ``q'(s_i)``, shape ``(N+1, n)``, in [rad/L].
            v_max: Joint speed limits ``> 0``, broadcastable to ``(N+1, n)``, in [rad/s].
            names: Optional row names, length ``n``.

        Returns:
            Rows with ``coef_u = 0``, ``coef_x = q'^2``, ``lower = -inf``,
            ``upper = v_max^2``.
        """
        dq = np.array(dq_ds, dtype=float)
        if dq.ndim != 2:
            raise ShapeError(f"dq_ds must have shape (N+1, n), got shape {dq.shape}")
        v = np.broadcast_to(np.asarray(v_max, dtype=float), dq.shape)
        if not np.all(v > 0):
            raise ShapeError(f"v_max must be positive, got {np.unique(v)}")
        return cls(
            np.zeros_like(dq),
            dq**2,
            np.full(dq.shape, -np.inf),
            v**2,
            None if names is None else tuple(names),
        )

    # ---------------------------------------------------------------- combine
    def stack(self, *others: PathInequalities) -> PathInequalities:
        """Return these rows followed by the rows of ``others`` (same nodes).

        Names are kept; unnamed parts get ``"row j"`` names numbered in the
        stacked result, so every stacked row stays identifiable.

        Raises:
            ShapeError: If the node counts differ.
        """
        parts = (self, *others)
        for part in others:
            if part.n_nodes != self.n_nodes:
                raise ShapeError(
                    f"cannot stack PathInequalities with {part.n_nodes} nodes onto "
                    f"{self.n_nodes} nodes"
                )
        names: list[str] = []
        offset = 0
        for part in parts:
            if part.names is None:
                names.extend(f"row {offset + k}" for k in range(part.n_rows))
            else:
                names.extend(part.names)
            offset += part.n_rows
        any_named = any(part.names is not None for part in parts)
        return PathInequalities(
            np.hstack([p.coef_u for p in parts]),
            np.hstack([p.coef_x for p in parts]),
            np.hstack([p.lower for p in parts]),
            np.hstack([p.upper for p in parts]),
            tuple(names) if any_named else None,
        )

    def select_rows(self, rows: Sequence[int]) -> PathInequalities:
        """Return the inequalities restricted to the given row indices."""
        idx = list(rows)
        names = None if self.names is None else tuple(self.names[k] for k in idx)
        return PathInequalities(
            self.coef_u[:, idx], self.coef_x[:, idx], self.lower[:, idx], self.upper[:, idx], names
        )

    def evaluate(self, u: npt.ArrayLike, x: npt.ArrayLike) -> FloatArray:
        """Return ``coef_u * u + coef_x * x`` at every node.

        Args:
            u: Path acceleration per node, shape ``(N+1,)``, in [L/s^2].
            x: Squared path velocity per node, shape ``(N+1,)``, in [L^2/s^2].

        Returns:
            The row values, shape ``(N+1, k)``.
        """
        u = np.asarray(u, dtype=float).reshape(-1, 1)
        x = np.asarray(x, dtype=float).reshape(-1, 1)
        return self.coef_u * u + self.coef_x * x
