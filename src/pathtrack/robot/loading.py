"""Load a robot by registry name or URDF path: :func:`load_robot`.

Names cover the URDFs shipped in ``robots/`` (``planar2``, ``planar3``) and the
arms of example-robot-data, whose PyPI wheel ships URDFs but no Python loader:
they are found under ``site-packages/cmeel.prefix/share/example-robot-data``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import importlib.resources
import os
import sys
import sysconfig
import tempfile
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path

import numpy.typing as npt
import pinocchio as pin

from pathtrack.exceptions import ModelError
from pathtrack.robot.model import RobotModel, check_inertias


@dataclasses.dataclass(frozen=True)
class RobotEntry:
    """A registry entry: where a named robot's URDF lies and how to set it up.

    Attributes:
        urdf: Path of the URDF, relative to its source folder.
        source: ``"shipped"`` (pathtrack's ``robots/``) or ``"example-robot-data"``.
        tool_frame: Default tool frame; None means the last frame of the model.
        locked_joints: Joints fixed by default (name -> value).
    """

    urdf: str
    source: str
    tool_frame: str | None = None
    locked_joints: tuple[tuple[str, float], ...] = ()


REGISTRY: dict[str, RobotEntry] = {
    "planar2": RobotEntry("planar2.urdf", "shipped", "tool"),
    "planar3": RobotEntry("planar3.urdf", "shipped", "tool"),
    "ur3": RobotEntry("ur_description/urdf/ur3_robot.urdf", "example-robot-data", "tool0"),
    "ur5": RobotEntry("ur_description/urdf/ur5_robot.urdf", "example-robot-data", "tool0"),
    "ur10": RobotEntry("ur_description/urdf/ur10_robot.urdf", "example-robot-data", "tool0"),
    "panda": RobotEntry(
        "panda_description/urdf/panda.urdf",
        "example-robot-data",
        "panda_hand_tcp",
        (("panda_finger_joint1", 0.0), ("panda_finger_joint2", 0.0)),
    ),
    "kinova": RobotEntry(
        "kinova_description/robots/kinova.urdf", "example-robot-data", "j2s6s200_end_effector"
    ),
    "xarm7": RobotEntry("xarm_description/urdf/xarm7.urdf", "example-robot-data", "link_eef"),
    "z1": RobotEntry(
        "z1_description/urdf/z1.urdf", "example-robot-data", "gripperStator",
        (("jointGripper", 0.0),),
    ),
    "so101": RobotEntry(
        "so_arm_description/urdf/so101.urdf", "example-robot-data", "gripper_frame_link",
        (("gripper", 0.0),),
    ),
}


def registry_urdf(name: str) -> Path:
    """The resolved path of a registry robot's URDF.

    Raises:
        ModelError: Unknown name, or example-robot-data not installed.
    """
    entry = REGISTRY.get(name)
    if entry is None:
        raise ModelError(f"{name!r} is not a robot name; names: {robot_names()}")
    if entry.source == "shipped":
        return (shipped_robots_dir() / entry.urdf).resolve()
    return (example_robot_data_dir() / "example-robot-data" / "robots" / entry.urdf).resolve()


def robot_names() -> list[str]:
    """Return the names :func:`load_robot` accepts."""
    return sorted(REGISTRY)


def shipped_robots_dir() -> Path:
    """Return the folder holding pathtrack's own URDFs (``robots/`` in the repository)."""
    return Path(str(importlib.resources.files("pathtrack.robots_data")))


def example_robot_data_dir() -> Path:
    """Return example-robot-data's share folder (the one ``package://`` URIs resolve in).

    Raises:
        ModelError: If example-robot-data is not installed.
    """
    candidates = [Path(sysconfig.get_paths()["purelib"]), Path(sysconfig.get_paths()["platlib"])]
    candidates += [Path(p) for p in sys.path if p.endswith("site-packages")]
    for base in candidates:
        share = base / "cmeel.prefix" / "share"
        if (share / "example-robot-data" / "robots").is_dir():
            return share
    raise ModelError(
        "example-robot-data is not installed (no cmeel.prefix/share/example-robot-data in "
        "site-packages); install it with `pip install example-robot-data`"
    )


def load_robot(
    source: str | os.PathLike[str],
    *,
    tool_frame: str | None = None,
    torque_limits: npt.ArrayLike | Mapping[str, float | tuple[float, float]] | None = None,
    friction: npt.ArrayLike | None = None,
    locked_joints: Mapping[str, float] | Sequence[str] | None = None,
    keep_default_locks: bool = True,
    package_dirs: Sequence[str | os.PathLike[str]] = (),
) -> RobotModel:
    """Load a robot arm by name or by URDF path.

    Args:
        source: A name from :func:`robot_names` or the path of a URDF file.
        tool_frame: Name of the tool frame; default: the registry's, else the
            last frame of the model.
        torque_limits: Override of the URDF's ``effort`` limits, in [N m]: an
            array of |tau| limits (nv,), an array of (lower, upper) pairs
            (nv, 2), or a mapping joint name -> limit or (lower, upper).
        friction: Viscous friction matrix ``Gamma`` of eq (6), shape (nv, nv)
            or its diagonal (nv,), in [N m s/rad]. Default zero.
        locked_joints: Joints to fix, in addition to the registry's default
            locks (panda's fingers): names (fixed at 0) or name -> value. A
            value given for a default-locked joint replaces its default value.
        keep_default_locks: Keep the registry's default locks (True). False
            locks exactly ``locked_joints``: ``locked_joints={},
            keep_default_locks=False`` loads panda with its 9 joints.
        package_dirs: Extra folders ``package://`` URIs resolve against.

    Returns:
        The robot model.

    Raises:
        ModelError: Unknown name, missing file, URDF that does not parse, bad
            inertia, unknown frame or joint.
        LimitsError: Missing or non-positive torque limits.
    """
    entry = REGISTRY.get(str(source))
    packages = [Path(p) for p in package_dirs]
    if entry is not None:
        base = shipped_robots_dir() if entry.source == "shipped" else example_robot_data_dir()
        if entry.source == "shipped":
            path = base / entry.urdf
        else:
            path = base / "example-robot-data" / "robots" / entry.urdf
            packages.append(base)
        name = str(source)
        default_tool = entry.tool_frame
        default_locked: Mapping[str, float] = dict(entry.locked_joints)
    else:
        path = Path(source)
        if not path.is_file():
            raise ModelError(
                f"{str(source)!r} is neither a robot name nor an existing URDF file; "
                f"names: {robot_names()}"
            )
        name = ""
        default_tool = None
        default_locked = {}
    full_model = parse_urdf(path, packages)
    name = name or full_model.name
    locked = dict(default_locked) if keep_default_locks else {}
    if isinstance(locked_joints, Mapping):
        locked.update({str(k): float(v) for k, v in locked_joints.items()})
    elif locked_joints is not None:
        locked.update({str(k): 0.0 for k in locked_joints})
    model = _lock(full_model, locked)
    return RobotModel(
        model,
        name=name,
        urdf_path=path,
        package_dirs=packages,
        locked_joints=locked,
        tool_frame=tool_frame if tool_frame is not None else default_tool,
        torque_limits=torque_limits,
        friction=friction,
    )


def parse_urdf(path: str | os.PathLike[str], package_dirs: Sequence[Path] = ()) -> pin.Model:
    """Build a Pinocchio model from a URDF file, with the parser's own messages on failure.

    The XML is read first (its errors carry line and column); Pinocchio's
    urdfdom parser prints its reasons on the C stderr, which is captured and
    put into the error.

    Raises:
        ModelError: If the file does not parse, or holds a value that is not a finite
            number, a negative mass or an inertia that is not positive semi-definite
            (:data:`pathtrack.robot.check.REFUSED_AT_LOAD`; ``pathtrack check`` reports
            the rest).
    """
    from pathtrack.robot.check import REFUSED_AT_LOAD, parse_xml, xml_findings

    path = Path(path)
    tree, findings = parse_xml(path)
    if tree is not None:
        findings = xml_findings(tree)
    refused = [f for f in findings if f.severity == "error" and f.code in REFUSED_AT_LOAD]
    if refused:
        first = refused[0]
        more = f" (and {len(refused) - 1} more: run `pathtrack check {path}`)" \
            if len(refused) > 1 else ""
        where = f", line {first.line}" if first.line else ""
        raise ModelError(f"URDF {path}{where}: {first.message}{more}")
    with _captured_c_stderr() as captured:
        try:
            model = pin.buildModelFromUrdf(str(path))
        except (ValueError, RuntimeError) as exc:
            error = exc
        else:
            error = None
    if error is not None:
        details = " ".join(
            line.strip().removeprefix("Error:").strip()
            for line in captured.text().splitlines()
            if line.strip() and not line.strip().startswith("at line")
        )
        raise ModelError(f"URDF {path} does not parse: {details or error}") from error
    check_inertias(model, f"URDF {path}")
    del package_dirs  # meshes are only needed by the viewer
    return model


def _lock(model: pin.Model, locked: Mapping[str, float]) -> pin.Model:
    if not locked:
        return model
    names = [model.names[j] for j in range(1, model.njoints)]
    q_ref = pin.neutral(model)
    ids = []
    for joint, value in locked.items():
        if joint not in names:
            raise ModelError(f"joint {joint!r} to lock not found; joints: {names}")
        j = model.getJointId(joint)
        if model.joints[j].nq == 1:
            q_ref[model.joints[j].idx_q] = value
        ids.append(j)
    return pin.buildReducedModel(model, ids, q_ref)


class _Captured:
    """What was written to the C stderr; filled when the context exits."""

    def __init__(self) -> None:
        self.output = ""

    def text(self) -> str:
        return self.output


@contextlib.contextmanager
def _captured_c_stderr() -> Iterator[_Captured]:
    """Redirect file descriptor 2 (C++ std::cerr) into a temporary file."""
    sys.stderr.flush()
    captured = _Captured()
    saved = os.dup(2)
    with tempfile.TemporaryFile("w+b") as sink:
        os.dup2(sink.fileno(), 2)
        try:
            yield captured
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            captured.output = sink.read().decode("utf-8", errors="replace")
