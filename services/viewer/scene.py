"""The viser side of the 3D scene: builds the robot and target trees once, then moves them
and redraws the overlay lines. One `SceneDriver` per browser, on that browser's own scene
(viser's `client.scene`): each draws its own mission at its own time. What does not depend on
the browser is shared: the space around (`setup_space`, on the server's scene, once), the
meshes' bytes and the robots' trees (built once per model), the poses of a state (computed
once however many browsers show it). Only called from the render thread (and from the
browser's GUI toggles, which viser serialises)."""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import viser

from services.coverage.colours import UNSEEN
from services.geometry import matrix_to_wxyz, quaternion_angle, quaternion_to_matrix, to_wxyz
from services.robot import catalog, load_fixed, load_robot

from . import mission as ms
from . import model as m
from .robot_scene import RobotScene, Visual, build_scene, robot_q

PATH_COLOUR = (60, 200, 255)  # planned path: cyan
TRACE_COLOUR = (255, 120, 30)  # probe trace: orange
TRAIL_COLOUR = (255, 60, 200)  # carrier CoM trail: magenta
START_AXES = ((150, 60, 60), (60, 150, 60), (60, 60, 150))  # start attitude: dim x, y, z
ATTITUDE_AXIS = 0.95  # m, longer than half the bus so the axes stick out of it
PRELOAD_SCALE = 1e-6
POSES_KEPT = 16  # states whose poses are kept: those the browsers show in one render, and more


@lru_cache(maxsize=64)
def _file_bytes(path: Path) -> bytes:
    return path.read_bytes()


def polyline(points: np.ndarray) -> np.ndarray:
    """(k, 3) points as (k-1, 2, 3) segments; one degenerate segment if k < 2."""
    p = np.asarray(points, np.float32).reshape(-1, 3)
    if len(p) < 2:
        p = np.zeros((2, 3), np.float32) if len(p) == 0 else np.vstack([p, p])
    return np.stack([p[:-1], p[1:]], axis=1)


# The trees of the robots and targets drawn (their URDFs read once, whichever browsers show
# them), keyed by what loads them and the very model loaded (a file changed on disk is another).
_trees: OrderedDict[tuple, tuple[object, RobotScene]] = OrderedDict()
_poses: OrderedDict[tuple, list] = OrderedDict()


def _kept(cache: OrderedDict, key: tuple, make, limit: int):
    got = cache.get(key)
    if got is None:
        got = cache[key] = make()
        while len(cache) > limit:
            cache.popitem(last=False)
    else:
        cache.move_to_end(key)
    return got


def robot_tree(name: str, ee_frame: str, digest: str = ""):
    """The robot (services.robot's, cached there) and its scene tree under /chaser."""
    robot = load_robot(name, ee_frame, digest)
    return robot, _kept(_trees, ("robot", id(robot), name, ee_frame, digest),
                        lambda: (robot, build_scene(robot.model, robot.urdf, "/chaser")), 8)[1]


def target_tree(model: str, digest: str = "") -> RobotScene:
    """A target's scene tree under /target (its model loaded again only if its file changed)."""
    urdf = catalog().locate(model, digest, "target")
    st = urdf.stat()
    return _kept(_trees, ("target", str(urdf), st.st_mtime_ns, st.st_size),
                 lambda: (None, build_scene(load_fixed(model, digest)[0], urdf, "/target")), 8)[1]


def tree_poses(tree: RobotScene, q: np.ndarray) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """`tree.poses(q)`, computed once for the browsers that show the same state."""
    return _kept(_poses, (id(tree), q.tobytes()), lambda: tree.poses(q), POSES_KEPT)


def setup_space(s: viser.SceneApi) -> None:
    """Space around the scene, the same for every browser: a dark background, a sun, and an
    environment for the metals to reflect."""
    s.set_up_direction("+z")
    s.world_axes.visible = False
    sky = np.linspace([14, 18, 34], [2, 3, 8], 64).astype(np.uint8)
    s.set_background_image(np.repeat(sky[:, None, :], 4, axis=1), format="png")
    # The environment the metals reflect (the gold foil, the silver MLI: without one they
    # are black) is viser's built-in default, which every page decodes as it opens anyway:
    # another one would make each page decode two, 5-10 s more of a frozen page in a
    # browser without a GPU (docs/decisions/0001).
    # No shadows: they cost a software-rendering browser (WebGL without a GPU) more than
    # half its frame rate, and in this scene they show little.
    s.configure_default_lights(True, cast_shadow=False)


@dataclass
class Layers:
    """What the View folder toggles."""

    robot: bool = True
    target: bool = True
    joint_frames: bool = False
    path: bool = True
    trace: bool = True
    drift: bool = True
    clearance: bool = True
    coverage: bool = True


class SceneDriver:
    """One browser's scene (`scene`: its client's SceneApi; a server's draws for all)."""

    def __init__(self, scene: viser.SceneApi) -> None:
        self.scene = scene
        self.layers = Layers()
        self.robot: RobotScene | None = None
        self.joints, self.wheels = 0, 0  # the arm's joints and the reaction wheels of `robot`
        self.robot_key: tuple[str, str, str] | None = None
        self.target_key: tuple | None = None
        self.target_model: str | None = None
        self.preloaded = False
        self.nodes: dict[str, viser.FrameHandle] = {}
        self.path_key: int | None = None
        self.coverage: viser.PointCloudHandle | None = None
        self.coverage_region: object | None = None  # the Region drawn (services.viewer.coverage)
        self._add_overlays()

    # ---- once

    def _add_overlays(self) -> None:
        s = self.scene
        self.path = s.add_line_segments("/overlays/path", polyline(np.zeros((0, 3))), PATH_COLOUR,
                                        thickness=0.006, visible=False)
        self.trace = s.add_line_segments("/overlays/trace", polyline(np.zeros((0, 3))), TRACE_COLOUR,
                                         thickness=0.016, visible=False)
        self.trail = s.add_line_segments("/drift/trail", polyline(np.zeros((0, 3))), TRAIL_COLOUR,
                                         thickness=0.01, visible=False)
        self.start_axes = s.add_line_segments("/drift/start", np.zeros((3, 2, 3), np.float32),
                                              np.zeros((3, 2, 3), np.uint8), thickness=0.02,
                                              visible=False)
        self.now_axes = s.add_frame("/drift/now", axes_length=ATTITUDE_AXIS, axes_radius=0.012,
                                    visible=False)
        self.drift_label = s.add_label("/drift/label", "", visible=False, anchor="bottom-right")
        self.com = s.add_icosphere("/drift/system_com", radius=0.03, color=(255, 255, 255),
                                   visible=False)
        self.gap = s.add_line_segments("/overlays/clearance", polyline(np.zeros((0, 3))), ms.GREEN,
                                       thickness=0.012, visible=False)
        self.gap_label = s.add_label("/overlays/clearance_label", "", visible=False, anchor="bottom-left")

    def _add_visuals(self, parent: str, visuals: tuple[Visual, ...]) -> None:
        for i, v in enumerate(visuals):
            name = f"{parent}/visual{i}" if len(visuals) > 1 else f"{parent}/visual"
            pose = {"position": v.origin.translation, "wxyz": matrix_to_wxyz(v.origin.rotation)}
            colour = tuple(int(255 * c) for c in (v.rgba or (0.7, 0.7, 0.72, 1.0))[:3])
            if v.kind == "mesh" and v.mesh is not None and v.mesh.suffix.lower() == ".glb":
                # The GLB as it is: its PBR materials (gold foil, solar cells, metal) survive.
                self.scene.add_glb(name, _file_bytes(v.mesh), scale=v.scale, cast_shadow=False,
                                   receive_shadow=False, **pose)
            elif v.kind == "mesh" and v.mesh is not None:
                import trimesh

                mesh = trimesh.load(v.mesh, force="mesh")
                mesh.apply_scale(v.scale)
                self.scene.add_mesh_trimesh(name, mesh, **pose)
            elif v.kind == "box":
                self.scene.add_box(name, colour, tuple(v.size), **pose)  # type: ignore[arg-type]
            elif v.kind == "cylinder":
                self.scene.add_cylinder(name, v.size[0], v.size[1], colour, **pose)
            elif v.kind == "sphere":
                self.scene.add_icosphere(name, v.size[0], colour, **pose)

    def show_robot(self, name: str, ee_frame: str, digest: str = "") -> RobotScene:
        """The robot tree under /chaser (built again only when the model changes); by the
        plan's digest where it is known (the model flown, fetched if this host lacks it)."""
        if self.robot is not None and self.robot_key == (name, ee_frame, digest):
            return self.robot
        robot, tree = robot_tree(name, ee_frame, digest)
        self.joints, self.wheels = robot.n, robot.nw
        self.scene.remove_by_name("/chaser")
        self.nodes = {}
        for node in tree.nodes:
            pose = node.placement
            self.nodes[node.path] = self.scene.add_frame(
                node.path, show_axes=self.layers.joint_frames and node.joint is not None,
                axes_length=0.18, axes_radius=0.007, position=pose.translation,
                wxyz=matrix_to_wxyz(pose.rotation),
                visible=self.layers.robot if node.path.count("/") == 2 else True)
            self._add_visuals(node.path, node.visuals)
        self.robot, self.robot_key = tree, (name, ee_frame, digest)
        return tree

    def hide_robot(self) -> None:
        for path, handle in self.nodes.items():
            if path.count("/") == 2:
                handle.visible = False

    def show_target(self, model: str | None, position, rotation, digest: str = "") -> None:
        """The target under /target at the mission's pose, hidden when it has none. Its meshes
        are sent once per model; a new pose only moves the node."""
        key = (model, tuple(position) if position is not None else None,
               None if rotation is None else tuple(np.asarray(rotation).ravel()))
        if key == self.target_key:
            return
        self.target_key = key
        if model is None:
            if self.target_model is not None:
                self.target_node.visible = False
            return
        if model != self.target_model:
            self.scene.remove_by_name("/target")
            self.target_model = None  # until built: a failure below leaves nothing half-made
            tree = target_tree(model, digest)
            self.target_node = self.scene.add_frame("/target", show_axes=False, visible=False)
            for node in tree.nodes:
                self.scene.add_frame(node.path, show_axes=False, position=node.placement.translation,
                                     wxyz=matrix_to_wxyz(node.placement.rotation))
                self._add_visuals(node.path, node.visuals)
            self.target_model = model
        if position is not None and rotation is not None:
            if self.preloaded:
                self._unpreload()
            self.target_node.position = position
            self.target_node.wxyz = matrix_to_wxyz(rotation)
            self.target_node.visible = self.layers.target

    def preload(self, robot: str = "chaser", ee_frame: str = "probe", target: str = "target") -> None:
        """Send the usual models before any mission, drawn a millionth of their size at the
        origin, so that a browser loads their meshes and compiles their shaders when the page
        opens. A browser compiles a node only when it is first shown, and without a GPU that
        freezes the page for ~10 s: hidden until a mission, it would be as the mission
        starts."""
        self.show_robot(robot, ee_frame)
        self.show_target(target, (0.0, 0.0, 0.0), np.eye(3))
        self.nodes["/chaser/base"].scale = PRELOAD_SCALE
        self.target_node.scale = PRELOAD_SCALE
        self.preloaded = True

    def _unpreload(self) -> None:
        if self.preloaded:
            self.preloaded = False
            if "/chaser/base" in self.nodes:
                self.nodes["/chaser/base"].scale = 1.0
            if self.target_model is not None:
                self.target_node.scale = 1.0

    # ---- every frame

    def draw_state(self, row: np.ndarray) -> None:
        assert self.robot is not None
        self._unpreload()
        # A wheeled robot's row has the wheels' angles after the joints (ms.WheelColumns):
        # the rotors turn with them.
        wheels = ms.WheelColumns.of(self.joints, self.wheels) if self.wheels else None
        angles = row[wheels.angles] if wheels is not None and len(row) > wheels.segment else ()
        q = robot_q(self.robot.model, row[ms.BASE], row[ms.BASE_Q], row[ms.Q:ms.Q + self.joints],
                    angles)
        for path, position, quat in tree_poses(self.robot, q):
            node = self.nodes[path]
            node.position = position
            node.wxyz = quat
        self.now_axes.position = row[ms.BASE_COM]
        self.now_axes.wxyz = to_wxyz(row[ms.BASE_Q])

    def draw_clearance(self, c: tuple | None) -> None:
        if c is None or not self.layers.clearance:
            self.gap.visible = self.gap_label.visible = False
            return
        pa, pb, distance, colour, (a, b) = c
        self.gap.points = polyline(np.array([pa, pb]))
        self.gap.colors = np.array(colour, np.uint8)
        self.gap_label.position = (np.asarray(pa) + np.asarray(pb)) / 2
        self.gap_label.text = ms.format_mm(distance)
        self.gap.visible = self.gap_label.visible = True

    def draw_overlays(self, ov: m.Overlays, row: np.ndarray | None, plan_id: int) -> None:
        if plan_id != self.path_key:
            self.path.points = polyline(ov.path)
            self.path_key = plan_id
        self.path.visible = self.layers.path and len(ov.path) > 1
        self.trace.points = polyline(ov.trace)
        self.trace.visible = self.layers.trace and len(ov.trace) > 1
        self.trail.points = polyline(ov.trail)
        drift = self.layers.drift and ov.base_start is not None
        self.trail.visible = drift and len(ov.trail) > 1
        if ov.base_start is not None:
            c0 = ov.base_start[:3]
            r0 = quaternion_to_matrix(ov.base_start[3:])
            self.start_axes.points = np.array(
                [[c0, c0 + ATTITUDE_AXIS * r0[:, i]] for i in range(3)], np.float32)
            self.start_axes.colors = np.array([[c, c] for c in START_AXES], np.uint8)
        self.start_axes.visible = self.now_axes.visible = drift and row is not None
        if row is not None and ov.base_start is not None:
            turned = math.degrees(quaternion_angle(ov.base_start[3:], row[ms.BASE_Q]))
            moved = float(np.linalg.norm(row[ms.BASE_COM] - ov.base_start[:3]))
            self.drift_label.text = f"base drift {turned:.2f}°, {moved * 1000:.1f} mm"
            self.drift_label.position = ov.base_start[:3] + np.array([0.0, 0.0, 0.6])
        self.drift_label.visible = drift and row is not None
        if ov.com is not None:
            self.com.position = ov.com
        self.com.visible = drift and ov.com is not None

    def draw_coverage(self, region, colours: np.ndarray | None, position, rotation) -> None:
        """The coverage region (services.viewer.coverage.Region, in the target's frame) at the
        target's pose, its samples coloured by looks (None: all grey, no looks known yet); the
        points sent again only for another region, the colours whenever they change."""
        if region is None or position is None or rotation is None:
            if self.coverage is not None:
                self.coverage.visible = False
            return
        if colours is None:
            colours = np.broadcast_to(np.array(UNSEEN, np.uint8), (len(region.points), 3))
        if region is not self.coverage_region or self.coverage is None:
            if self.coverage is not None:
                self.coverage.remove()
            self.coverage = self.scene.add_point_cloud(
                "/coverage", region.points, np.ascontiguousarray(colours),
                point_size=region.point_size, point_shape="square", precision="float32",
                point_shading="flat")
            self.coverage_region = region
        else:
            self.coverage.colors = np.ascontiguousarray(colours)
        self.coverage.position = position
        self.coverage.wxyz = matrix_to_wxyz(rotation)
        self.coverage.visible = self.layers.coverage and self.layers.target

    def set_joint_frames(self, show: bool) -> None:
        self.layers.joint_frames = show
        if self.robot is None:
            return
        for node in self.robot.nodes:
            if node.joint is not None:
                self.nodes[node.path].show_axes = show

    def set_robot_visible(self, show: bool) -> None:
        self.layers.robot = show
        for path, handle in self.nodes.items():
            if path.count("/") == 2:
                handle.visible = show

    def set_target_visible(self, show: bool) -> None:
        self.layers.target = show
        if self.target_model is not None and self.target_key is not None and self.target_key[1] is not None:
            self.target_node.visible = show
