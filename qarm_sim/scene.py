"""The arm as primitive shapes at their poses, for drawing it (robot_markers, videos).

Shapes come from the MJCF's visual geoms (sizes and colours as modelled); their poses from
MuJoCo's forward kinematics at the given joint angles, on a scratch MjData so that a
simulation's own state is never touched. Capsules become a cylinder and two spheres, since
RViz and Foxglove markers have no capsule.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray

from qarm_sim.models import model_path
from qarm_sim.specs import ARM_JOINTS

Vec = NDArray[np.float64]
KINDS = ("cube", "sphere", "cylinder")
REFERENCE_RGBA = (0.1, 0.4, 0.9, 1.0)  # the reference's tool path, in markers and videos alike
TRACE_RGBA = (0.1, 0.7, 0.2, 1.0)  # the true tool trace


@dataclass(frozen=True)
class Shape:
    """One primitive: kind in KINDS, centre (m), orientation (w, x, y, z), full extents (m), rgba."""

    kind: str
    position: tuple[float, float, float]
    quaternion: tuple[float, float, float, float]
    scale: tuple[float, float, float]
    rgba: tuple[float, float, float, float]


def _tuple3(v: Vec) -> tuple[float, float, float]:
    return float(v[0]), float(v[1]), float(v[2])


class ArmScene:
    """Forward kinematics of every visual geom of the arm (the floor plane left out)."""

    def __init__(self, xml_path: Path | str | None = None, model: mujoco.MjModel | None = None) -> None:
        self.model = model if model is not None else mujoco.MjModel.from_xml_path(str(xml_path or model_path()))
        self.data = mujoco.MjData(self.model)
        joints = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in ARM_JOINTS]
        self.qpos_index = np.array([self.model.jnt_qposadr[j] for j in joints])
        self.tool_site = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, "tool")
        plane = int(mujoco.mjtGeom.mjGEOM_PLANE)
        self.geoms = [g for g in range(self.model.ngeom) if int(self.model.geom_type[g]) != plane]
        self._quat = np.zeros(4)

    def pose(self, q: Sequence[float] | Vec) -> None:
        """Forward kinematics at joint angles q (rad, the four arm joints)."""
        self.data.qpos[self.qpos_index] = np.asarray(q, dtype=float)[: len(self.qpos_index)]
        mujoco.mj_kinematics(self.model, self.data)

    def tool_position(self) -> tuple[float, float, float]:
        """The tool point at the last `pose`."""
        return _tuple3(self.data.site_xpos[self.tool_site])

    def shapes(self, q: Sequence[float] | Vec) -> list[Shape]:
        """Every visual geom as primitives at joint angles q."""
        self.pose(q)
        out: list[Shape] = []
        m, d = self.model, self.data
        for g in self.geoms:
            kind = int(m.geom_type[g])
            size = m.geom_size[g]
            rgba = (float(m.geom_rgba[g][0]), float(m.geom_rgba[g][1]), float(m.geom_rgba[g][2]),
                    float(m.geom_rgba[g][3]))
            mujoco.mju_mat2Quat(self._quat, d.geom_xmat[g])
            quat = (float(self._quat[0]), float(self._quat[1]), float(self._quat[2]), float(self._quat[3]))
            centre = d.geom_xpos[g]
            if kind == int(mujoco.mjtGeom.mjGEOM_BOX):
                out.append(Shape("cube", _tuple3(centre), quat, _tuple3(2.0 * size), rgba))
            elif kind == int(mujoco.mjtGeom.mjGEOM_SPHERE):
                r = 2.0 * float(size[0])
                out.append(Shape("sphere", _tuple3(centre), quat, (r, r, r), rgba))
            elif kind in (int(mujoco.mjtGeom.mjGEOM_CYLINDER), int(mujoco.mjtGeom.mjGEOM_CAPSULE)):
                r, half = float(size[0]), float(size[1])
                out.append(Shape("cylinder", _tuple3(centre), quat, (2 * r, 2 * r, 2 * half), rgba))
                if kind == int(mujoco.mjtGeom.mjGEOM_CAPSULE):
                    axis = d.geom_xmat[g].reshape(3, 3)[:, 2]
                    for end in (centre - half * axis, centre + half * axis):
                        out.append(Shape("sphere", _tuple3(end), quat, (2 * r, 2 * r, 2 * r), rgba))
        return out
