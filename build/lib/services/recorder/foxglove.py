"""What a recording adds so that a Foxglove 3D panel shows the mission: the transform tree of
the robot (and the target), the robot description, the planned path and the probe's trace.

Pure functions of the mission's own messages (as parsed JSON), so the recorder service and
`flyalong simulate` derive the very same Foxglove messages from the same states. Every stamp is
the log time of the message it was derived from: Foxglove looks transforms up by stamp.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from services.robot import Robot

WORLD = "world"
IDENTITY_POSE = {"position": {"x": 0.0, "y": 0.0, "z": 0.0},
                 "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}
PLAN_COLOR = {"r": 0.2, "g": 0.8, "b": 0.3, "a": 1.0}
TRACE_COLOR = {"r": 1.0, "g": 0.55, "b": 0.1, "a": 1.0}


def stamp(ns: int) -> dict:
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _transform(ts: dict, parent: str, child: str, xyzquat) -> dict:
    x, y, z, qx, qy, qz, qw = xyzquat
    return {"timestamp": ts, "parent_frame_id": parent, "child_frame_id": child,
            "translation": {"x": x, "y": y, "z": z},
            "rotation": {"x": qx, "y": qy, "z": qz, "w": qw}}


@dataclass
class _Moving:
    parent: str
    child: str
    joint: int
    left: pin.SE3 | None  # parent link frame -> joint frame, None if identity
    right: pin.SE3 | None  # joint frame -> child link frame


class FrameTree:
    """world -> base link -> every link, named as in the URDF (the names Foxglove's URDF layer
    uses): the moving ones from one forward-kinematics pass per state, the fixed ones (links on
    fixed joints, the target) constant but sent with every state, so any instant of a recording
    has the whole tree."""

    def __init__(self, robot: Robot, static: list[tuple[str, str, list[float]]] = ()) -> None:
        m = robot.model
        self.model = m
        self.data = m.createData()
        frames = list(m.frames)
        link_of: dict[int, int] = {}  # joint -> index of its child link's frame
        for i, f in enumerate(frames):
            if f.type == pin.FrameType.BODY and frames[f.parentFrame].type == pin.FrameType.JOINT:
                link_of.setdefault(f.parentJoint, i)
        self.base = frames[link_of[1]].name
        base_placement = frames[link_of[1]].placement
        self.base_offset = None if base_placement.isIdentity() else base_placement
        self.moving: list[_Moving] = []
        for j in range(2, m.njoints):
            parent, child = frames[link_of[m.parents[j]]], frames[link_of[j]]
            self.moving.append(_Moving(
                parent.name, child.name, j,
                None if parent.placement.isIdentity() else parent.placement.inverse(),
                None if child.placement.isIdentity() else child.placement))
        self.fixed: list[tuple[str, str, list[float]]] = list(static)
        for i, f in enumerate(frames):
            if f.type != pin.FrameType.BODY or i in link_of.values():
                continue
            parent = self._parent_link(frames, i)
            rel = frames[parent].placement.inverse() * f.placement  # both relative to the joint
            self.fixed.append((frames[parent].name, f.name, pin.SE3ToXYZQUAT(rel).tolist()))

    @staticmethod
    def _parent_link(frames: list, i: int) -> int:
        """The BODY frame a fixed link hangs from (through its fixed joint's frame)."""
        k = frames[i].parentFrame
        while frames[k].type != pin.FrameType.BODY:
            k = frames[k].parentFrame
        return k

    def transforms(self, state: dict, ns: int) -> dict:
        """foxglove.FrameTransforms of one RobotState (parsed JSON) at log time `ns`."""
        ts = stamp(ns)
        base = state["base"]
        q = np.array([*base["position"], *base["quaternion"], *state["q"]], dtype=float)
        pin.forwardKinematics(self.model, self.data, q)
        world_base = [*base["position"], *base["quaternion"]]
        if self.base_offset is not None:
            world_base = pin.SE3ToXYZQUAT(pin.XYZQUATToSE3(np.array(world_base)) * self.base_offset).tolist()
        out = [_transform(ts, WORLD, self.base, world_base)]
        for mv in self.moving:
            rel = self.data.liMi[mv.joint]
            if mv.left is not None:
                rel = mv.left * rel
            if mv.right is not None:
                rel = rel * mv.right
            out.append(_transform(ts, mv.parent, mv.child, pin.SE3ToXYZQUAT(rel).tolist()))
        out.extend(_transform(ts, p, c, xyzquat) for p, c, xyzquat in self.fixed)
        return {"transforms": out}


def base_only_transforms(state: dict, ns: int) -> dict:
    """The tree when the robot cannot be loaded (no spec seen, or a bad robot): the base and the
    probe, straight from the state."""
    ts = stamp(ns)
    b, e = state["base"], state["ee"]
    return {"transforms": [_transform(ts, WORLD, "base", [*b["position"], *b["quaternion"]]),
                           _transform(ts, WORLD, "probe", [*e["position"], *e["quaternion"]])]}


_URDF_ROOT = re.compile(r"<link\s+name\s*=\s*\"([^\"]+)\"")
_MESH = re.compile(r"(<mesh\s+[^>]*filename\s*=\s*\")([^\"]+)(\")")


def urdf_root_link(text: str) -> str:
    """The URDF's root link: the first link that is no joint's child."""
    links = _URDF_ROOT.findall(text)
    children = set(re.findall(r"<child\s+link\s*=\s*\"([^\"]+)\"", text))
    roots = [name for name in links if name not in children]
    return roots[0] if roots else (links[0] if links else "target")


def description_for_foxglove(urdf: Path) -> str:
    """The URDF with relative mesh paths made absolute `file://` URLs: an embedded description
    has no location of its own to resolve them against (Foxglove desktop opens them; a viewer
    that cannot still draws the collision shapes)."""
    text = urdf.read_text()

    def absolute(m: re.Match) -> str:
        name = m.group(2)
        if "://" in name or name.startswith("/"):
            return m.group(0)
        return f"{m.group(1)}{(urdf.parent / name).resolve().as_uri()}{m.group(3)}"

    return _MESH.sub(absolute, text)


def line_entity(entity_id: str, ns: int, points: list, color: dict, thickness: float) -> dict:
    return {"timestamp": stamp(ns), "frame_id": WORLD, "id": entity_id,
            "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": False, "metadata": [],
            "arrows": [], "cubes": [], "spheres": [], "cylinders": [],
            "lines": [{"type": 0, "pose": IDENTITY_POSE, "thickness": thickness,
                       "scale_invariant": False,
                       "points": [{"x": p[0], "y": p[1], "z": p[2]} for p in points],
                       "color": color, "colors": [], "indices": []}],
            "triangles": [], "texts": [], "models": []}


def planned_path(plan: dict, ns: int) -> dict:
    """foxglove.SceneUpdate with the plan's display sampling of the probe path as a line."""
    return {"deletions": [], "entities": [line_entity("planned-path", ns, plan["path"],
                                                      PLAN_COLOR, 0.004)]}


@dataclass
class ProbeTrace:
    """The probe's path so far, as one line entity replaced about once a simulated second.

    Each update holds the whole trace (so the last message alone, which a player shows after a
    seek, draws it all), thinned to at most `cap` points by doubling the sampling interval
    whenever the cap is reached: bounded size per message, deterministic for a given stream."""

    cap: int = 1000
    interval: float = 0.05  # s of simulated time between kept points, doubled as needed
    period: float = 1.0  # s of simulated time between updates
    points: list[tuple[float, list[float]]] = field(default_factory=list)
    last: tuple[float, list[float]] | None = None
    next_update: float = 0.0
    pending: bool = False  # states since the last update

    def add(self, t: float, position: list[float]) -> bool:
        """Add a state's probe position; True when an update is due."""
        self.last = (t, position)
        self.pending = True
        if not self.points or t - self.points[-1][0] >= self.interval:
            self.points.append((t, position))
            if len(self.points) > self.cap:
                self.points = self.points[::2]
                self.interval *= 2
        if t >= self.next_update:
            self.next_update = t + self.period
            return True
        return False

    def update(self, ns: int) -> dict:
        self.pending = False
        pts = [p for _, p in self.points]
        if self.last is not None and self.points and self.last[0] > self.points[-1][0]:
            pts.append(self.last[1])
        return {"deletions": [], "entities": [line_entity("probe-trace", ns, pts, TRACE_COLOR,
                                                          0.006)]}
