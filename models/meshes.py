"""Visual meshes (binary glTF) of the chaser and the target, built from models/dimensions.py.

Called by build_models.main() as `write_all(models_dir)`. Every mesh is expressed in its link's
frame (the URDF visual origin is identity) and stays roughly inside the link's collision
primitives, so what is drawn is what is collision-checked. Parts are grouped by finish, one
glTF primitive with one PBR material per finish. The only randomness (the MLI crinkles) comes
from fixed seeds, and every number is written on a 1 um grid (_quantised), so the output is
the same on any machine.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import dimensions as dims
import numpy as np
import trimesh
from trimesh.visual.material import PBRMaterial
from trimesh.visual.texture import TextureVisuals

Vec = Sequence[float]

# Segment counts: enough for round silhouettes at viewer distances, small enough for the web.
ROUND = 32  # joint housings, flanges
TUBE = 24  # booms and bodies
SMALL = 12  # thrusters, bolts, struts
SMOOTH_ANGLE = math.radians(40)  # adjacent faces closer than this are shaded smooth
RAIL = 0.03  # square aluminium bar along the bus edges
# The grid every vertex and normal is written on (1 um; a normal off unit length by <1e-6).
QUANTUM = 1e-6


@dataclass(frozen=True)
class Finish:
    color: tuple[float, float, float]
    metallic: float
    roughness: float


FINISHES: dict[str, Finish] = {
    "gold_mli": Finish((0.93, 0.66, 0.22), 1.0, 0.38),
    "silver_mli": Finish((0.70, 0.71, 0.74), 1.0, 0.3),
    "radiator_white": Finish((0.93, 0.93, 0.91), 0.0, 0.45),
    "osr_silver": Finish((0.78, 0.80, 0.84), 0.9, 0.12),
    "solar_cell": Finish((0.05, 0.09, 0.30), 0.35, 0.22),
    # Shows between the cells as the visible grid and forms the panel back.
    "panel_substrate": Finish((0.72, 0.73, 0.76), 0.5, 0.45),
    "aluminium": Finish((0.76, 0.77, 0.79), 1.0, 0.35),
    "arm_white": Finish((0.88, 0.88, 0.86), 0.05, 0.5),
    "dark_metal": Finish((0.20, 0.20, 0.22), 0.9, 0.5),
    "carbon": Finish((0.07, 0.07, 0.08), 0.2, 0.35),
    "lens_black": Finish((0.01, 0.01, 0.015), 0.0, 0.05),
    "white_paint": Finish((0.95, 0.95, 0.93), 0.0, 0.6),
}


class Parts:
    """The meshes of one link, grouped by finish; each group becomes one glTF primitive."""

    def __init__(self) -> None:
        self._groups: dict[str, list[trimesh.Trimesh]] = {}

    def add(self, finish: str, mesh: trimesh.Trimesh, flat: bool = False) -> None:
        """Add a mesh, split at sharp edges so exported normals give crisp box edges and
        round cylinders; `flat` keeps every facet visible (the MLI crinkles)."""
        if flat:
            shaded = mesh.copy()
            shaded.unmerge_vertices()
            normals = np.repeat(shaded.face_normals, 3, axis=0)
        else:
            shaded = trimesh.graph.smooth_shade(mesh, angle=SMOOTH_ANGLE)
            normals = shaded.vertex_normals
        part = trimesh.Trimesh(shaded.vertices, shaded.faces, vertex_normals=normals,
                               process=False)
        self._groups.setdefault(finish, []).append(part)

    def glb(self, name: str) -> bytes:
        scene = trimesh.Scene()
        for finish, meshes in self._groups.items():
            scene.add_geometry(_merged(meshes, finish), geom_name=f"{name}_{finish}",
                               node_name=f"{name}_{finish}")
        return scene.export(file_type="glb", include_normals=True)


def _quantised(a: np.ndarray, step: float = QUANTUM) -> np.ndarray:
    """Every coordinate on a grid of `step`: the last bits of a sin, a cross product or a sum
    differ between numpy builds, CPUs and their SIMD paths, and float32 keeps enough of them
    to change the file; on a grid they land on the same float32 everywhere (a value would have
    to sit within 1e-16 of a half-step to round differently). -0.0 becomes 0.0."""
    return np.round(np.asarray(a, float) / step) * step + 0.0


def _merged(meshes: list[trimesh.Trimesh], finish: str) -> trimesh.Trimesh:
    # Concatenated by hand: the normals must survive exactly as shaded in Parts.add.
    offsets = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
    f = FINISHES[finish]
    material = PBRMaterial(name=finish, baseColorFactor=[*f.color, 1.0],
                           metallicFactor=f.metallic, roughnessFactor=f.roughness)
    return trimesh.Trimesh(
        vertices=_quantised(np.vstack([m.vertices for m in meshes])),
        faces=np.vstack([m.faces + o for m, o in zip(meshes, offsets, strict=True)]),
        vertex_normals=_quantised(np.vstack([m.vertex_normals for m in meshes])),
        visual=TextureVisuals(material=material),
        process=False,
    )


# ---------------------------------------------------------------------------------------------
# Geometry helpers. A "pose" is a 4x4 transform; lathed parts are built about its z axis.

E = np.eye(3)


def _unit(v: Vec) -> np.ndarray:
    a = np.asarray(v, float)
    return a / np.linalg.norm(a)


def _frame(origin: Vec, z_axis: Vec, x_hint: Vec | None = None) -> np.ndarray:
    """Pose with the given origin and z axis; x is x_hint (default: whichever of x, y is
    less parallel to z) made orthogonal to z."""
    z = _unit(z_axis)
    hint = np.asarray(x_hint if x_hint is not None else (E[0] if abs(z[0]) < 0.9 else E[1]),
                      float)
    x = _unit(hint - (hint @ z) * z)
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack((x, np.cross(z, x), z))
    pose[:3, 3] = origin
    return pose


def _axis(name: str) -> np.ndarray:
    return E["xyz".index(name)]


def _lathe(profile: Sequence[tuple[float, float]], pose: np.ndarray,
           sections: int = ROUND) -> trimesh.Trimesh:
    """Revolve a counter-clockwise (radius, z) profile about the pose's z axis."""
    mesh = trimesh.creation.revolve(np.asarray(profile, float), sections=sections)
    mesh.apply_transform(pose)
    return mesh


def _cylinder(radius: float, z0: float, z1: float, pose: np.ndarray,
              sections: int = ROUND) -> trimesh.Trimesh:
    return _lathe([(0, z0), (radius, z0), (radius, z1), (0, z1)], pose, sections)


def _ring(r_in: float, r_out: float, z0: float, z1: float, pose: np.ndarray,
          sections: int = ROUND) -> trimesh.Trimesh:
    return _lathe([(r_in, z0), (r_out, z0), (r_out, z1), (r_in, z1), (r_in, z0)], pose,
                  sections)


def _rod(p0: Vec, p1: Vec, radius: float, sections: int = TUBE) -> trimesh.Trimesh:
    """A cylinder from point p0 to point p1."""
    d = np.asarray(p1, float) - np.asarray(p0, float)
    return _cylinder(radius, 0.0, float(np.linalg.norm(d)), _frame(p0, d), sections)


def _box(extents: Vec, center: Vec, pose: np.ndarray | None = None) -> trimesh.Trimesh:
    local = np.eye(4)
    local[:3, 3] = center
    return trimesh.creation.box(extents, local if pose is None else pose @ local)


def _tiles(size: tuple[float, float], counts: tuple[int, int], gap: float,
           pose: np.ndarray) -> trimesh.Trimesh:
    """A grid of separate quads in the pose's xy plane facing +z, `gap` apart: solar cells
    or radiator mirrors, the gaps showing the panel beneath as a grid."""
    (su, sv), (nu, nv) = size, counts
    pu, pv = su / nu, sv / nv
    corners = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    verts, faces = [], []
    for i in range(nu):
        for j in range(nv):
            lo = np.array([-su / 2 + i * pu + gap / 2, -sv / 2 + j * pv + gap / 2])
            quad = lo + corners * [pu - gap, pv - gap]
            base = len(verts) * 4
            verts.append(np.column_stack((quad, np.zeros(4))))
            faces += [[base, base + 1, base + 2], [base, base + 2, base + 3]]
    mesh = trimesh.Trimesh(np.vstack(verts), faces, process=False)
    mesh.apply_transform(pose)
    return mesh


def _crinkled_box(extents: Vec, cell: float, depth: float, seed: int) -> trimesh.Trimesh:
    """A box blanketed in MLI: each face a grid whose inner nodes sink by up to `depth`,
    so the flat-shaded facets catch the light like crinkled foil. The box edges stay
    straight (and the whole stays inside the collision box)."""
    rng = np.random.default_rng(seed)
    ext = np.asarray(extents, float)
    faces = []
    for k in range(3):
        for s in (1.0, -1.0):
            u, v = E[(k + 1) % 3] * s, E[(k + 2) % 3]  # u x v = s e_k: faces outward
            su, sv = ext[(k + 1) % 3], ext[(k + 2) % 3]
            nu, nv = max(2, round(su / cell)), max(2, round(sv / cell))
            gu, gv = np.meshgrid(np.linspace(-0.5, 0.5, nu + 1), np.linspace(-0.5, 0.5, nv + 1),
                                 indexing="ij")
            sink = rng.uniform(0.0, depth, gu.shape)
            sink[[0, -1], :] = 0.0
            sink[:, [0, -1]] = 0.0
            pts = (np.outer(gu.ravel() * su, u) + np.outer(gv.ravel() * sv, v)
                   + np.outer(s * ext[k] / 2 - sink.ravel() * s, E[k]))
            idx = np.arange((nu + 1) * (nv + 1)).reshape(nu + 1, nv + 1)
            a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
            tris = np.concatenate([np.stack([a, b, c], -1), np.stack([a, c, d], -1)])
            faces.append(trimesh.Trimesh(pts, tris.reshape(-1, 3), process=False))
    return trimesh.util.concatenate(faces)


# ---------------------------------------------------------------------------------------------
# Spacecraft parts shared by the carrier and the target.


def _edge_rails(parts: Parts, extents: Vec, bar: float) -> None:
    """Square aluminium bars along the twelve bus edges, flush with the faces."""
    ext = np.asarray(extents, float)
    for k in range(3):
        i, j = (k + 1) % 3, (k + 2) % 3
        size = np.full(3, bar)
        size[k] = ext[k]
        for si in (1, -1):
            for sj in (1, -1):
                c = np.zeros(3)
                c[i], c[j] = si * (ext[i] - bar) / 2, sj * (ext[j] - bar) / 2
                parts.add("aluminium", _box(size, c))


def _radiator(parts: Parts, pose: np.ndarray, size: tuple[float, float],
              counts: tuple[int, int]) -> None:
    """A white radiator panel standing 4 mm proud of a face (the pose's xy plane, +z out),
    tiled with silver optical solar reflectors."""
    parts.add("radiator_white", _box((*size, 0.004), (0, 0, 0.002), pose))
    parts.add("osr_silver", _tiles((size[0] - 0.02, size[1] - 0.02), counts, 0.006,
                                   pose @ _frame((0, 0, 0.0045), E[2])), flat=True)


def _solar_wing(parts: Parts, side: float, bus_half_y: float, gap: float, size: Vec,
                panels: int, cell: float) -> None:
    """Yoke and hinged panels of one wing (side = +1 for +y, -1 for -y), cells facing +z."""
    wx, wy, wz = size
    inner = bus_half_y + gap  # wing inner edge
    # Solar array drive on the bus side, then a V yoke of struts out to a hinge bar.
    drive = _frame((0, side * bus_half_y, 0), (0, side, 0))
    parts.add("aluminium", _cylinder(0.065, 0.0, 0.35 * gap, drive))
    parts.add("dark_metal", _cylinder(0.022, 0.3 * gap, 0.6 * gap, drive, SMALL))
    apex = (0.0, side * (bus_half_y + 0.6 * gap), 0.0)
    hinge_y = side * (inner - 0.012)
    for sx in (1, -1):
        parts.add("carbon", _rod(apex, (sx * 0.35 * wx, hinge_y, 0), 0.012, SMALL))
    parts.add("aluminium", _rod((-0.38 * wx, hinge_y, 0), (0.38 * wx, hinge_y, 0), 0.01,
                                SMALL))
    # Panels with hinge gaps between them; the cells sit 1 mm over the substrate.
    hinge_gap = 0.02
    py = (wy - (panels - 1) * hinge_gap) / panels
    thick = 0.8 * wz
    for n in range(panels):
        y = side * (inner + n * (py + hinge_gap) + py / 2)
        parts.add("panel_substrate", _box((wx, py, thick), (0, y, 0)))
        counts = (max(1, round(wx / cell)), max(1, round(py / cell)))
        parts.add("solar_cell", _tiles((wx - 0.02, py - 0.02), counts, 0.005,
                                       _frame((0, y, thick / 2 + 0.001), E[2])), flat=True)
        if n:
            edge_y = y - side * (py + hinge_gap) / 2
            for sx in (1, -1):
                parts.add("aluminium", _rod((sx * 0.3 * wx, edge_y - 0.015, 0),
                                            (sx * 0.3 * wx, edge_y + 0.015, 0), 0.006, SMALL))


def _thruster(parts: Parts, base: Vec, direction: Vec) -> None:
    """A small monopropellant thruster: valve block and a bell nozzle along `direction`."""
    pose = _frame(base, direction)
    parts.add("aluminium", _cylinder(0.014, 0.0, 0.02, pose, SMALL))
    bell = [(0.0, 0.02), (0.007, 0.02), (0.012, 0.045), (0.022, 0.065), (0.019, 0.065),
            (0.0, 0.04)]
    parts.add("dark_metal", _lathe(bell, pose, SMALL))


def _corner_thrusters(parts: Parts, extents: Vec, faces_z: Sequence[float],
                      inset: float) -> None:
    """One thruster near each corner of the given z faces, canted out from the bus."""
    hx, hy, hz = (e / 2 for e in extents)
    for sz in faces_z:
        for sx in (1, -1):
            for sy in (1, -1):
                base = (sx * (hx - inset), sy * (hy - inset), sz * hz)
                _thruster(parts, base, (0.35 * sx, 0.35 * sy, sz))


# ---------------------------------------------------------------------------------------------
# The carrier (body 0).


def _arm_mount(parts: Parts, bus: np.ndarray) -> None:
    """Flange for joint 1 (axis: the mount frame's z) on a pedestal from the bus face it
    points out of. The joint's zero turn (JOINT_ZERO_DEG) is about that axis, so it does not
    move the flange."""
    pose = np.eye(4)
    pose[:3, :3] = dims.rpy_matrix(dims.MOUNT_RPY)
    pose[:3, 3] = dims.MOUNT_XYZ
    flange_r, flange_t = 1.1 * dims.ARM[0].radius, 0.016
    parts.add("aluminium", _cylinder(flange_r, -flange_t, 0.0, pose))
    for k in range(8):
        a = 2 * math.pi * (k + 0.5) / 8
        bolt = pose @ _frame((0.92 * flange_r * math.cos(a), 0.92 * flange_r * math.sin(a), 0),
                             E[2])
        parts.add("dark_metal", _cylinder(0.004, 0.0, 0.004, bolt, 8))
    # Pedestal: the hull of the flange's back face and its projection onto the bus face.
    face = int(np.argmax(np.abs(pose[:3, 2])))
    side = math.copysign(1.0, pose[face, 2])
    half = bus / 2
    a = np.linspace(0, 2 * math.pi, ROUND, endpoint=False)
    rim = np.column_stack((0.95 * flange_r * np.cos(a), 0.95 * flange_r * np.sin(a),
                           np.full_like(a, -flange_t), np.ones_like(a)))
    rim = (pose @ rim.T).T[:, :3]
    foot = rim.copy()
    foot[:, face] = side * (half[face] - 0.005)
    parts.add("arm_white", trimesh.convex.convex_hull(np.vstack((rim, foot))))
    # Base plate under the pedestal, kept clear of the edge bars.
    lo, hi = foot.min(axis=0) - 0.03, foot.max(axis=0) + 0.03
    lo, hi = np.maximum(lo, -half + RAIL), np.minimum(hi, half - RAIL)
    size = hi - lo
    size[face] = 0.008
    centre = (lo + hi) / 2
    centre[face] = side * (half[face] + 0.004)
    parts.add("aluminium", _box(tuple(size), tuple(centre)))


def _camera(parts: Parts, pose: np.ndarray) -> None:
    """A small inspection camera box with its lens along the pose's +z."""
    parts.add("dark_metal", _box((0.07, 0.07, 0.06), (0, 0, 0.03), pose))
    parts.add("aluminium", _ring(0.014, 0.022, 0.06, 0.075, pose, SMALL))
    parts.add("lens_black", _cylinder(0.014, 0.06, 0.072, pose, SMALL))


def carrier_parts() -> Parts:
    bus = np.asarray(dims.CARRIER_BUS, float)
    hx, hy, hz = bus / 2
    parts = Parts()
    parts.add("gold_mli", _crinkled_box(bus - 0.002, 0.1, 0.006, seed=1), flat=True)
    _edge_rails(parts, bus, RAIL)
    # Radiators on the top and the aft (-x) face, clear of the edge bars and the arm mount.
    _radiator(parts, _frame((0.02, 0, hz), E[2]), (0.85, 1.0), (7, 8))
    _radiator(parts, _frame((-hx, 0, -0.05), -E[0], E[1]), (0.95, 0.75), (8, 6))
    # A launch adapter ring on the bottom face.
    parts.add("aluminium", _ring(0.3, 0.34, 0.0, 0.03, _frame((0, 0, -hz), -E[2])))
    for side in (1.0, -1.0):
        _solar_wing(parts, side, hy, dims.WING_GAP, dims.WING_SIZE, panels=2, cell=0.075)
    _corner_thrusters(parts, bus, (1.0, -1.0), inset=0.05)
    _arm_mount(parts, bus)
    _camera(parts, _frame((hx, 0.3, -0.2), E[0], E[1]))
    # Star trackers on the top face, aft of the radiator, looking up and outboard.
    for sy in (1, -1):
        pose = _frame((-hx + 0.08, sy * 0.25, hz), (-0.3, 0.4 * sy, 1))
        parts.add("dark_metal", _cylinder(0.03, 0.0, 0.05, pose, SMALL))
        parts.add("aluminium", _lathe([(0.02, 0.05), (0.028, 0.05), (0.04, 0.1), (0.034, 0.1),
                                       (0.02, 0.055), (0.02, 0.05)], pose, SMALL))
    return parts


# ---------------------------------------------------------------------------------------------
# The arm. Link i's frame is at joint i (axis JOINT_AXES[i-1]); joint i+1 (axis
# JOINT_AXES[i], same orientation) or the probe tip sits at OFFSETS[i-1].


def _joint_housing(parts: Parts, pose: np.ndarray, radius: float, z0: float, z1: float,
                   band_z: float) -> None:
    """An actuator can on the pose's z axis (the joint axis) from z0 to z1, chamfered, with
    a dark band at band_z where the rotating halves meet."""
    c = 0.12 * radius
    parts.add("aluminium", _lathe([(0, z0), (radius - c, z0), (radius, z0 + c),
                                   (radius, z1 - c), (radius - c, z1), (0, z1)], pose))
    parts.add("dark_metal", _ring(0.9 * radius, 1.02 * radius, band_z - 0.005, band_z + 0.005,
                                  pose))


def _housing_at(parts: Parts, origin: Vec, axis: str, radius: float,
                roll_side: float) -> np.ndarray:
    """Housing of a joint at `origin`: a pitch can (axis across the link) is centred on the
    joint; a roll can (axis z, along the link) lies on the module's side of the joint plane
    (roll_side: +1 above it, -1 below). Returns the centre of the can."""
    o = np.asarray(origin, float)
    if axis != "z":
        half = 0.8 * radius
        pose = _frame(o, _axis(axis))
        _joint_housing(parts, pose, 0.9 * radius, -half, half, 0.0)
        for s in (1, -1):  # output hubs on both ends
            z0, z1 = sorted((s * half, s * (half + 0.004)))
            parts.add("dark_metal", _cylinder(0.4 * radius, z0, z1, pose))
        return o
    length = 1.4 * radius
    z0, z1 = (0.0, length) if roll_side > 0 else (-length, 0.0)
    _joint_housing(parts, _frame(o, E[2]), 0.9 * radius, z0, z1, 0.0)
    return o + roll_side * length / 2 * E[2]


def module_parts(i: int) -> Parts:
    """Double-joint module: housings on joints i+1 and i+2 and a beam between them."""
    link, off = dims.ARM[i], np.asarray(dims.OFFSETS[i], float)
    parts = Parts()
    # Roll cans sit on the module's side of their joint plane: the proximal one towards the
    # module's far end, the distal one away from where the next link leaves.
    a = _housing_at(parts, (0, 0, 0), dims.JOINT_AXES[i], link.radius,
                    roll_side=math.copysign(1.0, off[2]))
    b = _housing_at(parts, off, dims.JOINT_AXES[i + 1], link.radius,
                    roll_side=-math.copysign(1.0, dims.OFFSETS[i + 1][2]))
    # Thin enough that its end caps stay hidden inside both cans.
    parts.add("arm_white", _rod(a, b, 0.6 * link.radius))
    return parts


def _boom_end(parts: Parts, joint: np.ndarray, inward: np.ndarray, axis: str, radius: float,
              neighbour_radius: float) -> float:
    """End fitting of a boom at a joint; returns how far along the boom the fitting reaches.
    At a pitch joint the boom enters the neighbour's housing (radius 0.9 of the neighbour's,
    see _housing_at), so collar and flange stand clear of it; at a roll joint a flange is
    the joint's interface plane and the collar starts inside it."""
    if axis == "z":
        face = _frame(joint, E[2])
        parts.add("aluminium", _cylinder(radius, 0.0, 0.012, face))
        parts.add("dark_metal", _ring(0.85 * radius, 1.01 * radius, 0.0, 0.004, face))
        start, flange = 0.006, 0.012
    else:
        start, flange = 0.0, 0.9 * neighbour_radius + 0.01
    pose = _frame(joint, inward)
    reach = flange + 0.04
    parts.add("aluminium", _cylinder(0.9 * radius, start, reach, pose, TUBE))
    parts.add("aluminium", _ring(0.85 * radius, radius, flange, flange + 0.012, pose))
    return reach


def boom_parts(i: int) -> Parts:
    """Boom: a carbon tube from joint i+1 to joint i+2 with metal end fittings."""
    link, off = dims.ARM[i], np.asarray(dims.OFFSETS[i], float)
    direction = _unit(off)
    parts = Parts()
    near = _boom_end(parts, np.zeros(3), direction, dims.JOINT_AXES[i], link.radius,
                     dims.ARM[i - 1].radius)
    far = _boom_end(parts, off, -direction, dims.JOINT_AXES[i + 1], link.radius,
                    dims.ARM[i + 1].radius)
    # The tube ends inside the collars, so no cap shows (or fights with a collar's cap).
    inset = 0.02
    parts.add("carbon", _rod((near - inset) * direction, off - (far - inset) * direction,
                             0.8 * link.radius))
    return parts


def detector_parts(i: int) -> Parts:
    """End detector: adapter on the last roll joint, a body to the sensor head, and the
    head at the probe tip, its lens looking along +z (the probe boresight)."""
    link, tip = dims.ARM[i], np.asarray(dims.OFFSETS[i], float)
    r = link.radius
    parts = Parts()
    parts.add("aluminium", _cylinder(0.9 * r, 0.0, 0.012, np.eye(4)))
    head = _frame(tip, E[2])
    head_len = 0.075
    parts.add("arm_white", _rod((0, 0, 0.006), tip - (head_len / 2) * E[2], 0.6 * r))
    c = 0.1 * r
    parts.add("dark_metal", _lathe([(0, -head_len), (0.8 * r - c, -head_len),
                                    (0.8 * r, c - head_len), (0.8 * r, -0.012),
                                    (0, -0.012)], head))
    parts.add("aluminium", _ring(0.75 * r, 0.82 * r, -0.05, -0.04, head))
    parts.add("aluminium", _ring(0.55 * r, 0.72 * r, -0.012, 0.0, head))
    # Slightly domed lens, recessed in its ring.
    parts.add("lens_black", _lathe([(0, -0.012), (0.55 * r, -0.012), (0.55 * r, -0.005),
                                    (0.3 * r, -0.003), (0, -0.0025)], head))
    return parts


def arm_parts(i: int) -> Parts:
    kind = dims.ARM[i].kind
    builder = {"module": module_parts, "boom": boom_parts, "detector": detector_parts}[kind]
    return builder(i)


# ---------------------------------------------------------------------------------------------
# The target.


def _inspected_face(parts: Parts, half_z: float) -> None:
    """Detail on the +z face, all within 2 cm of it: a radiator, instrument boxes, a window."""
    top = _frame((0, 0, half_z), E[2])
    _radiator(parts, top @ _frame((0, 0.33, 0), E[2]), (1.2, 0.6), (10, 5))
    boxes = (((-0.4, -0.33), (0.34, 0.26, 0.018), "gold_mli"),
             ((0.38, -0.4), (0.24, 0.2, 0.015), "dark_metal"),
             ((0.4, -0.12), (0.16, 0.12, 0.012), "white_paint"))
    for (x, y), size, finish in boxes:
        parts.add(finish, _box(size, (x, y, size[2] / 2), top))
    window = top @ _frame((0.02, -0.3, 0), E[2])
    parts.add("aluminium", _ring(0.045, 0.06, 0.0, 0.012, window))
    parts.add("lens_black", _cylinder(0.045, 0.0, 0.008, window))


def _dish(parts: Parts) -> None:
    """Mast and dish antenna filling target_link()'s mast and dish cylinders (on the -z
    side, axis z): a paraboloid shell opening away from the bus, its rim at the far end."""
    prims = {p.name: p for p in dims.target_link().collisions}
    mast, dish = prims["mast"], prims["dish"]
    (mast_r, mast_len), (radius, thick) = mast.size, dish.size
    # Lathe frames pointing away from the bus (-z), from the cylinders' near ends.
    mast_top = _frame((0, 0, mast.xyz[2] + mast_len / 2), -E[2])
    parts.add("aluminium", _cylinder(0.85 * mast_r, 0.0, mast_len, mast_top, TUBE))
    dish_top = _frame((0, 0, dish.xyz[2] + thick / 2), -E[2])
    shell = 0.012
    depth = thick - shell
    rs = np.linspace(0.0, radius, 12)
    back = [(r, depth * (r / radius) ** 2) for r in rs]
    front = [(r, shell + depth * (r / radius) ** 2) for r in rs[::-1]]
    parts.add("white_paint", _lathe([*back, *front], dish_top, 48))
    # Feed horn at the dish centre, within the dish depth.
    parts.add("dark_metal", _lathe([(0, shell), (0.3 * mast_r, shell), (0.8 * mast_r, 0.9 * thick),
                                    (0.0, 0.9 * thick)], dish_top, SMALL))


def target_parts() -> Parts:
    bus = np.asarray(dims.TARGET_BUS, float)
    hy, hz = bus[1] / 2, bus[2] / 2
    parts = Parts()
    parts.add("silver_mli", _crinkled_box(bus - 0.002, 0.125, 0.007, seed=2), flat=True)
    _edge_rails(parts, bus, RAIL)
    _inspected_face(parts, hz)
    for side in (1.0, -1.0):
        _solar_wing(parts, side, hy, dims.TARGET_ARRAY_GAP, dims.TARGET_ARRAY, panels=3,
                    cell=0.1)
    _dish(parts)
    _corner_thrusters(parts, bus, (-1.0,), inset=0.06)
    return parts


def write_all(models_dir: Path) -> None:
    """Write the chaser's and the target's GLBs next to their URDFs."""
    chaser, target = models_dir / "chaser" / "meshes", models_dir / "target" / "meshes"
    for folder in (chaser, target):
        folder.mkdir(parents=True, exist_ok=True)
    (chaser / "carrier.glb").write_bytes(carrier_parts().glb("carrier"))
    for i, link in enumerate(dims.ARM):
        (chaser / f"{link.name}.glb").write_bytes(arm_parts(i).glb(link.name))
    (target / "target.glb").write_bytes(target_parts().glb("target"))
