"""The robot's shapes for meshcat, and which links are at a torque limit."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import coal
import numpy as np
import numpy.typing as npt
import pinocchio as pin

from pathtrack.arrays import FloatArray
from pathtrack.robot.model import RobotModel
from pathtrack.viewer._common import BoolArray, IntArray, PlaybackError


@dataclasses.dataclass(frozen=True, eq=False)
class RobotGeometry:
    """The shapes of a robot for display, on a model matching ``robot.model``.

    Attributes:
        model: The Pinocchio model the shapes hang on (reduced like the
            robot's when it has locked joints).
        visual: The URDF's visual shapes.
        light: One shape set per joint for the overlays (the red links and
            the nominal robot): the joint's collision shapes when it has any
            (coarse meshes, small in an HTML file), else its visual shapes.
        dof_joint: Pinocchio joint index of each velocity coordinate, shape ``(nv,)``.
    """

    model: pin.Model
    visual: pin.GeometryModel
    light: pin.GeometryModel
    dof_joint: IntArray

    def joints_at_limit(self, saturated: npt.ArrayLike) -> BoolArray:
        """Return which joints are at a limit, shape ``(F, njoints)``, from ``(F, nv)`` flags."""
        flags = np.atleast_2d(np.asarray(saturated, dtype=bool))
        out = np.zeros((flags.shape[0], self.model.njoints), dtype=bool)
        for k, joint in enumerate(self.dof_joint):
            out[:, joint] |= flags[:, k]
        return out

    def links_at_limit(
        self, saturated: npt.ArrayLike, geometry: pin.GeometryModel | None = None
    ) -> BoolArray:
        """Return which shapes take the limit colour, shape ``(F, ngeoms)``.

        A shape takes it while a degree of freedom of its parent joint (the
        joint that drives the link) is saturated.

        Args:
            saturated: Saturation flags, shape ``(F, nv)`` (e.g.
                :attr:`PlaybackFrames.saturated`).
            geometry: The shape set; default :attr:`visual`.
        """
        geometry = self.visual if geometry is None else geometry
        joints = self.joints_at_limit(saturated)
        parents = np.array([obj.parentJoint for obj in geometry.geometryObjects], dtype=int)
        return joints[:, parents] if parents.size else np.zeros((joints.shape[0], 0), bool)

    def poses(self, q: npt.ArrayLike, geometry: pin.GeometryModel | None = None) -> FloatArray:
        """Return the world poses of the shapes at each configuration.

        Args:
            q: Configurations, shape ``(F, nq)`` or ``(nq,)``.
            geometry: The shape set; default :attr:`visual`.

        Returns:
            ``(x, y, z, qx, qy, qz, qw)`` per shape, shape ``(F, ngeoms, 7)``, in [m].
        """
        geometry = self.visual if geometry is None else geometry
        qs = np.atleast_2d(np.asarray(q, dtype=float))
        data, gdata = self.model.createData(), pin.GeometryData(geometry)
        out = np.empty((qs.shape[0], geometry.ngeoms, 7))
        for f, qf in enumerate(qs):
            pin.forwardKinematics(self.model, data, qf)
            pin.updateGeometryPlacements(self.model, data, geometry, gdata)
            for g in range(geometry.ngeoms):
                out[f, g] = pin.SE3ToXYZQUAT(gdata.oMg[g])
        return out

    def joint_origins(self, q: npt.ArrayLike) -> FloatArray:
        """Return the joint origins at each configuration, shape ``(F, njoints, 3)``, in [m]."""
        qs = np.atleast_2d(np.asarray(q, dtype=float))
        data = self.model.createData()
        out = np.empty((qs.shape[0], self.model.njoints, 3))
        for f, qf in enumerate(qs):
            pin.forwardKinematics(self.model, data, qf)
            for j in range(self.model.njoints):
                out[f, j] = data.oMi[j].translation
        return out


def load_geometry(robot: RobotModel) -> RobotGeometry:
    """Build the display shapes of a robot from its URDF (see :class:`RobotGeometry`).

    The visual and collision models are built on the full URDF model and
    reduced with the robot's locked joints, like the robot's own model.

    Raises:
        PlaybackError: If the URDF's meshes cannot be found, or the shapes'
            model does not match ``robot.model``.
    """
    if robot.urdf_path is None:
        raise PlaybackError(f"robot {robot.name!r} was built in code (RobotModel."
                            "from_pinocchio): it has no URDF, so no shapes to draw")
    urdf = str(robot.urdf_path)
    dirs = [str(p) for p in robot.package_dirs]
    try:
        full = pin.buildModelFromUrdf(urdf)
        visual = pin.buildGeomFromUrdf(full, urdf, pin.GeometryType.VISUAL, package_dirs=dirs)
        collision = pin.buildGeomFromUrdf(
            full, urdf, pin.GeometryType.COLLISION, package_dirs=dirs)
    except (ValueError, RuntimeError) as exc:
        raise PlaybackError(
            f"cannot build the shapes of robot {robot.name!r} from {urdf}: {exc}; if a "
            "package:// mesh is not found, pass its folder to load_robot(package_dirs=[...])"
        ) from exc
    model = full
    if robot.locked_joints:
        q_ref = pin.neutral(full)
        ids = []
        for name, value in robot.locked_joints.items():
            j = full.getJointId(name)
            if full.joints[j].nq == 1:
                q_ref[full.joints[j].idx_q] = value
            ids.append(j)
        model, (visual, collision) = pin.buildReducedModel(full, [visual, collision], ids, q_ref)
    names = [model.names[j] for j in range(1, model.njoints)]
    if model.nq != robot.nq or names != robot.joint_names:
        raise PlaybackError(
            f"the shapes' model of {urdf} has joints {names} (nq = {model.nq}) but robot "
            f"{robot.name!r} has {robot.joint_names} (nq = {robot.nq})"
        )
    dof_joint = np.empty(model.nv, dtype=np.int64)
    for j in range(1, model.njoints):
        joint = model.joints[j]
        dof_joint[joint.idx_v:joint.idx_v + joint.nv] = j
    return RobotGeometry(model=model, visual=visual, light=_light_shapes(visual, collision),
                         dof_joint=dof_joint)


def _light_shapes(visual: pin.GeometryModel, collision: pin.GeometryModel) -> pin.GeometryModel:
    """Per joint, the collision shapes if there are any, else the visual ones (copied)."""
    with_collision = {obj.parentJoint for obj in collision.geometryObjects}
    light = pin.GeometryModel()
    for source, keep in ((collision, lambda j: True),
                         (visual, lambda j: j not in with_collision)):
        for obj in source.geometryObjects:
            if keep(obj.parentJoint):
                copy = obj.copy()
                copy.name = f"{len(light.geometryObjects)}_{obj.name}"
                copy.overrideMaterial = True  # meshes take the overlay colour too
                if copy.meshPath and isinstance(copy.geometry, coal.BVHModelBase):
                    # Send the triangles, not the file: the viewer then computes
                    # normals (STL files often hold zero normals: black shading).
                    # The loaded triangles are already scaled.
                    copy.meshPath = ""
                    copy.meshScale = np.ones(3)
                light.addGeometryObject(copy)
    return light


def _subset(geometry: pin.GeometryModel, keep: Sequence[bool]) -> pin.GeometryModel:
    out = pin.GeometryModel()
    for obj, wanted in zip(geometry.geometryObjects, keep, strict=True):
        if wanted:
            out.addGeometryObject(obj.copy())
    return out



def _parents(geometry: pin.GeometryModel) -> IntArray:
    return np.array([obj.parentJoint for obj in geometry.geometryObjects], dtype=np.int64)


def _matrix(pose: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """Return the 4x4 transform of an XYZQUAT pose with the shape's scale applied."""
    T = pin.XYZQUATToSE3(pose).homogeneous
    T[:3, :3] *= scale  # scale the columns (the shape's own axes)
    return T
