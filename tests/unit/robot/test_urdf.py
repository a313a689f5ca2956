"""The one URDF/SRDF reader (services/robot/urdf.py), checked against what Pinocchio (urdfdom)
loads from the same committed files: the links, the joints (origins, axes, limits), the
collision shapes (kinds, sizes, origins), the visuals' meshes and the SRDF's pairs; then bad
input, with the words the callers show."""

from __future__ import annotations

import math
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
import pytest

from services.robot import (
    UrdfError,
    check_robot,
    load_fixed,
    load_robot,
    mesh_references,
    parse_srdf,
    parse_urdf,
    read_srdf,
    read_urdf,
)
from services.robot.urdf import Geometry, Origin
from tests.support.paths import ROOT

CHASER = ROOT / "models" / "chaser" / "chaser.urdf"
CHASER_SRDF = ROOT / "models" / "chaser" / "chaser.srdf"
TARGET = ROOT / "models" / "target" / "target.urdf"


def se3(origin: Origin | None) -> pin.SE3:
    if origin is None:
        return pin.SE3.Identity()
    return pin.SE3(pin.rpy.rpyToMatrix(*origin.rpy), np.array(origin.xyz))


def assert_same_place(a: pin.SE3, b: pin.SE3) -> None:
    np.testing.assert_allclose(a.homogeneous, b.homogeneous, rtol=0, atol=1e-12)


def assert_same_shape(geometry: Geometry | None, shape: object) -> None:
    """The URDF's <box>/<cylinder> is the coal shape Pinocchio made of it (coal keeps halves)."""
    assert geometry is not None
    if isinstance(shape, coal.Box):
        assert geometry.kind == "box"
        np.testing.assert_allclose(geometry.size, 2 * np.asarray(shape.halfSide), rtol=1e-15)
    elif isinstance(shape, coal.Cylinder):
        assert geometry.kind == "cylinder"
        assert geometry.radius == pytest.approx(shape.radius, rel=1e-15)
        assert geometry.length == pytest.approx(2 * shape.halfLength, rel=1e-15)
    else:
        raise AssertionError(f"a shape the committed models do not have: {shape!r}")


def assert_collisions_are_pinocchios(urdf_path, model: pin.Model, geometry: pin.GeometryModel) -> None:
    """Link by link, in order: as many <collision> as geometry objects, each the same shape at
    the same place (Pinocchio's placement is in the parent joint's frame: the link frame's
    placement, then the <origin>)."""
    links = {link.name: link for link in read_urdf(urdf_path).links}
    objects: dict[str, list[pin.GeometryObject]] = {}
    for g in geometry.geometryObjects:
        objects.setdefault(model.frames[g.parentFrame].name, []).append(g)
    assert {name for name, link in links.items() if link.collisions} == set(objects)
    assert sum(len(link.collisions) for link in links.values()) == geometry.ngeoms
    for name, gs in objects.items():
        collisions = links[name].collisions
        assert len(collisions) == len(gs), name
        for c, g in zip(collisions, gs, strict=True):
            assert_same_shape(c.geometry, g.geometry)
            assert_same_place(g.placement, model.frames[g.parentFrame].placement * se3(c.origin))


def test_the_chasers_links_and_joints_are_pinocchios(chaser):
    urdf = read_urdf(CHASER)
    assert (urdf.name, urdf.root) == (chaser.name, "robot") == ("chaser", "robot")
    bodies = [f.name for f in chaser.model.frames if f.type == pin.FrameType.BODY]
    assert sorted(link.name for link in urdf.links) == sorted(bodies)
    assert len(urdf.links) == 8 and len(urdf.joints) == 7
    movable = [j for j in urdf.joints if j.type != "fixed"]
    assert [j.name for j in movable] == list(chaser.joint_names)
    assert [j.type for j in urdf.joints] == ["revolute"] * 6 + ["fixed"]
    limits = [j.limit for j in movable]
    assert all(limit is not None for limit in limits)
    np.testing.assert_array_equal([lim.lower for lim in limits], chaser.lower)
    np.testing.assert_array_equal([lim.upper for lim in limits], chaser.upper)
    np.testing.assert_array_equal([lim.velocity for lim in limits], chaser.rate_limit)
    np.testing.assert_array_equal([lim.effort for lim in limits], chaser.effort_limit)
    assert limits[0].upper == pytest.approx(2 * math.pi, abs=1e-6)


def test_the_chasers_joint_origins_and_axes_place_the_links_as_pinocchio_does(chaser):
    """At a configuration with every joint turned, each child link's frame is its parent's,
    then the joint's <origin>, then the turn about its <axis>: Pinocchio's forward kinematics."""
    model, data = chaser.model, chaser.model.createData()
    angles = np.array([0.3, -0.7, 1.1, 0.4, -1.3, 2.0])
    base = pin.SE3(pin.rpy.rpyToMatrix(0.1, 0.2, 0.3), np.array([1.0, -2.0, 0.5]))
    pin.framesForwardKinematics(model, data, chaser.configuration(base, angles))
    movable = iter(angles)
    for joint in read_urdf(CHASER).joints:
        assert joint.parent is not None and joint.child is not None
        turn = pin.SE3.Identity()
        if joint.type != "fixed":
            turn = pin.SE3(pin.exp3(np.array(joint.axis) * next(movable)), np.zeros(3))
        expected = data.oMf[model.getFrameId(joint.parent)] * se3(joint.origin) * turn
        assert_same_place(data.oMf[model.getFrameId(joint.child)], expected)
    assert read_urdf(CHASER).joints[0].axis == (0.0, 0.0, 1.0)


def test_the_chasers_collision_shapes_are_pinocchios(chaser):
    assert_collisions_are_pinocchios(CHASER, chaser.model, chaser.collision)
    carrier = read_urdf(CHASER).links[0]
    assert [c.name for c in carrier.collisions] == ["carrier_bus", "carrier_wing_left",
                                                    "carrier_wing_right"]
    assert carrier.collisions[1].origin is not None and carrier.collisions[1].origin.xyz == (0.0, 1.65, 0.0)


def test_the_chasers_visual_meshes_are_the_ones_pinocchio_loads(chaser):
    visual = pin.buildGeomFromUrdf(chaser.model, str(CHASER), pin.VISUAL, package_dirs=[str(CHASER.parent)])
    urdf = read_urdf(CHASER)
    meshes = {link.name: [CHASER.parent / v.geometry.filename for v in link.visuals
                          if v.geometry is not None and v.geometry.kind == "mesh"]
              for link in urdf.links}
    loaded: dict[str, list] = {}
    for g in visual.geometryObjects:
        loaded.setdefault(chaser.model.frames[g.parentFrame].name, []).append(g.meshPath)
    assert {k: v for k, v in meshes.items() if v} == {k: [Path(p) for p in v] for k, v in loaded.items()}
    assert sum(len(link.visuals) for link in urdf.links) == visual.ngeoms == 7
    assert urdf.materials == ()  # the meshes are GLB: their own PBR materials
    refs = mesh_references(CHASER.read_text())
    assert refs == tuple(str(p.relative_to(CHASER.parent)) for v in meshes.values() for p in v)
    assert all((CHASER.parent / ref).is_file() for ref in refs)


def test_the_chasers_srdf_pairs_are_the_ones_pinocchio_removes(chaser):
    srdf = read_srdf(CHASER_SRDF)
    assert (srdf.name, srdf.root, len(srdf.disabled_collisions)) == ("chaser", "robot", 6)
    assert {p.reason for p in srdf.disabled_collisions} == {"Adjacent"}
    assert (srdf.disabled_collisions[0].link1, srdf.disabled_collisions[0].link2) == ("carrier", "link1")
    # Pinocchio's own SRDF reader: it removes every geometry pair of each disabled link pair.
    geometry = pin.GeometryModel()
    for g in chaser.collision.geometryObjects:
        geometry.addGeometryObject(g)
    geometry.addAllCollisionPairs()
    before = len(geometry.collisionPairs)
    pin.removeCollisionPairs(chaser.model, geometry, str(CHASER_SRDF))
    shapes = {link.name: len(link.collisions) for link in read_urdf(CHASER).links}
    removed = sum(shapes[p.link1] * shapes[p.link2] for p in srdf.disabled_collisions)
    assert before - len(geometry.collisionPairs) == removed == 8


def test_the_target_is_pinocchios():
    model, geometry = load_fixed("target")
    urdf = read_urdf(TARGET)
    assert urdf.name == model.name == "target"
    assert [link.name for link in urdf.links] == ["target_bus"] and urdf.joints == ()
    assert model.njoints == 1  # the universe only: a rigid body
    assert_collisions_are_pinocchios(TARGET, model, geometry)
    assert [c.name for c in urdf.links[0].collisions] == [
        "target_bus_bus", "target_bus_array_left", "target_bus_array_right", "target_bus_dish",
        "target_bus_mast"]
    assert mesh_references(TARGET.read_bytes()) == ("meshes/target.glb",)


def test_a_text_and_its_file_read_alike():
    """parse_urdf(str or bytes) and read_urdf(path) are one reading, of the file load_robot loads."""
    robot = load_robot("chaser")
    assert read_urdf(robot.urdf) == parse_urdf(robot.urdf.read_text()) == parse_urdf(robot.urdf.read_bytes())


def test_what_is_absent_is_none_and_origins_default_to_zero():
    urdf = parse_urdf("""<robot name="r">
      <material name="red"><color rgba="1 0 0 1"/></material>
      <link name="a">
        <visual><geometry><sphere/></geometry><material name="red"/></visual>
        <visual><origin xyz="1 2 3"/><geometry><mesh filename="m.stl" scale="2 2 2"/></geometry>
          <material><color/></material></visual>
        <visual/>
        <collision><geometry><capsule radius="0.1" length="1"/></geometry></collision>
      </link>
      <link name="b"/>
      <joint name="j" type="fixed"><child link="b"/><parent/></joint>
    </robot>""")
    first, second, third = urdf.links[0].visuals
    assert first.origin is None and first.geometry == Geometry("sphere")
    assert first.geometry.radius is None and first.material is not None
    assert (first.material.name, first.material.has_color) == ("red", False)
    assert urdf.materials[0].rgba == (1.0, 0.0, 0.0, 1.0)
    assert second.origin is not None and (second.origin.xyz, second.origin.rpy) == ((1.0, 2.0, 3.0),
                                                                                  (0.0, 0.0, 0.0))
    assert second.geometry is not None and second.geometry.scale == (2.0, 2.0, 2.0)
    assert second.material is not None and second.material.has_color and second.material.rgba is None
    assert third.geometry is None and third.material is None
    collision = urdf.links[0].collisions[0]
    assert (collision.name, collision.geometry.kind if collision.geometry else None) == ("", "capsule")
    joint = urdf.joints[0]
    assert (joint.parent, joint.child, joint.origin, joint.limit, joint.axis) == ("", "b", None, None,
                                                                                   (1.0, 0.0, 0.0))
    assert parse_urdf('<robot><joint name="k"/></robot>').joints[0].parent is None


def test_a_number_that_is_no_number_fails_only_where_it_is_used():
    """urdfdom drops a <collision> or <visual> whose numbers do not parse and loads the model:
    reading the file does not fail either, using the value does (float()'s words)."""
    urdf = parse_urdf('<robot name="r"><link name="a"><collision><origin xyz="0 0 x"/>'
                      '<geometry><box size="a b c"/></geometry></collision></link></robot>')
    collision = urdf.links[0].collisions[0]
    assert collision.geometry is not None and collision.geometry.size_text == "a b c"
    with pytest.raises(ValueError, match="could not convert string to float: 'a'"):
        collision.geometry.size  # noqa: B018
    with pytest.raises(ValueError, match="could not convert string to float: 'x'"):
        collision.origin.xyz  # type: ignore[union-attr]  # noqa: B018


def test_an_srdf_pair_without_a_link_is_read_as_none():
    pairs = parse_srdf('<robot><group><disable_collisions link1="a" reason="Never"/></group></robot>')
    assert [(p.link1, p.link2, p.reason) for p in pairs.disabled_collisions] == [("a", None, "Never")]


def test_the_chasers_stowed_state_is_one_value_per_joint_in_radians(chaser):
    srdf = read_srdf(CHASER_SRDF)
    states = srdf.group_states
    assert list(states) == ["stowed"]
    assert list(states["stowed"]) == list(chaser.joint_names)
    assert srdf.group_state("stowed").group == "arm" and srdf.group_state("home") is None
    degrees = [math.degrees(float(v)) for v in states["stowed"].values()]
    np.testing.assert_allclose(degrees, [180, -160, -55, 0, 270, 0], atol=1e-7)


def test_group_states_are_read_as_written():
    """Every <group_state> in order, its joints' values as text; absent attributes None; the
    first of a name is the one group_states gives."""
    srdf = parse_srdf('<robot><group_state name="a" group="arm"><joint name="j1" value="0.5"/>'
                      '<joint value="x"/></group_state><group_state group="g"/>'
                      '<group_state name="a"><joint name="j2" value="1"/></group_state></robot>')
    assert [(s.name, s.group, s.joints) for s in srdf.states] == [
        ("a", "arm", (("j1", "0.5"), (None, "x"))), (None, "g", ()), ("a", None, (("j2", "1"),))]
    assert srdf.group_states == {"a": {"j1": "0.5", None: "x"}}
    assert parse_srdf("<robot/>").states == () and parse_srdf("<robot/>").group_states == {}


@pytest.mark.parametrize("read", [parse_urdf, parse_srdf, mesh_references])
def test_text_that_is_not_xml(read):
    with pytest.raises(UrdfError) as err:
        read("<robot name='x'><link name='a'></robot>")
    assert err.value.parser == "mismatched tag: line 1, column 33"
    assert err.value.message == "not XML: mismatched tag: line 1, column 33"
    assert str(err.value) == f"{err.value.field}: not XML: mismatched tag: line 1, column 33"
    assert isinstance(err.value, ValueError)


def test_a_file_that_is_not_xml_is_named_by_its_path(tmp_path):
    path = tmp_path / "broken.urdf"
    path.write_text("not xml <")
    with pytest.raises(UrdfError) as err:
        read_urdf(path)
    assert str(err.value) == f"{path}: not XML: syntax error: line 1, column 0"
    with pytest.raises(FileNotFoundError):
        read_urdf(tmp_path / "absent.urdf")


def test_the_root_must_be_robot_where_it_is_checked():
    """check_robot (and mesh_references) name the field and the kind, in the upload's words;
    parse_urdf only says what the root is."""
    with pytest.raises(UrdfError) as err:
        check_robot("<sdf/>", "urdf")
    assert (err.value.field, err.value.message) == ("urdf", "the root element is <sdf>, a URDF's is <robot>")
    with pytest.raises(UrdfError, match=r"^srdf: the root element is <sdf>, a SRDF's is <robot>$"):
        check_robot(b"<sdf/>", "srdf")
    with pytest.raises(UrdfError, match=r"^urdf: the root element is <sdf>, a URDF's is <robot>$"):
        mesh_references('<sdf><mesh filename="a.stl"/></sdf>')
    assert check_robot(CHASER_SRDF.read_text(), "srdf") is None
    assert parse_urdf("<sdf/>").root == "sdf"


def test_mesh_references_are_every_mesh_wherever_it_is():
    """The upload's check: a <mesh> outside a link's visual or collision is named too, and one
    without a filename is ''."""
    text = ('<robot name="r"><link name="a"><collision><geometry><mesh filename="c.stl"/></geometry>'
            '</collision><visual><geometry><mesh/></geometry></visual></link>'
            '<gazebo><mesh filename="../../x.stl"/></gazebo></robot>')
    assert mesh_references(text) == ("c.stl", "", "../../x.stl")
