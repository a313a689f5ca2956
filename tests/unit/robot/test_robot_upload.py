"""services.robot.upload: a model sent over the network becomes a registered name only once it
loads, and nothing in it leads out of its folder."""

from __future__ import annotations

import numpy as np
import pytest

from services.collision.exclusions import exclusion_file, read_exclusions
from services.robot import (
    MODELS_DIR,
    Catalog,
    UploadError,
    _catalog,
    _loader,
    install_model,
    known_models,
    load_robot,
    resolve_urdf,
)

CHASER = MODELS_DIR / "chaser"


def chaser_upload() -> tuple[str, dict[str, bytes]]:
    files = {f"meshes/{p.name}": p.read_bytes() for p in (CHASER / "meshes").iterdir()}
    return (CHASER / "chaser.urdf").read_text(), files


SRDF = (CHASER / "chaser.srdf").read_text()


@pytest.fixture
def uploads(tmp_path, monkeypatch):
    monkeypatch.setenv("FLYALONG_ROBOTS", str(tmp_path))
    return tmp_path


def test_an_uploaded_copy_of_the_chaser_is_the_chaser(uploads):
    urdf, files = chaser_upload()
    folder = install_model("chaser-copy", urdf, files, srdf=SRDF)
    assert folder == uploads / "chaser-copy" and "chaser-copy" in known_models()
    assert (folder / "chaser-copy.srdf").read_text() == SRDF
    assert sorted(p.name for p in uploads.iterdir()) == ["chaser-copy"]  # no staging left
    copy, original = load_robot("chaser-copy"), load_robot("chaser")
    assert copy.urdf == folder / "chaser-copy.urdf"
    assert copy.n == original.n and copy.mass == pytest.approx(original.mass, rel=1e-15)
    assert copy.collision.ngeoms == original.collision.ngeoms
    assert np.array_equal(copy.effort_limit, original.effort_limit)
    # the collision check leaves out the same pairs
    pairs = [read_exclusions(exclusion_file(r.urdf)) for r in (copy, original)]
    assert pairs[0] == pairs[1] != []


def test_an_srdf_that_is_no_srdf_is_refused(uploads):
    urdf, files = chaser_upload()
    with pytest.raises(UploadError, match="not XML") as err:
        install_model("bad-srdf", urdf, files, srdf="<robot")
    assert err.value.field == "srdf" and list(uploads.iterdir()) == []


def test_an_uploaded_srdf_with_a_bad_stowed_state_is_the_srdfs_fault(uploads):
    """The stowed pose is read with the robot: a joint it does not have is the `srdf` field's
    error, named by the uploaded file's name (not the staging folder's)."""
    urdf, files = chaser_upload()
    bad = SRDF.replace('name="joint6" value="0"', 'name="wrist" value="0"')
    with pytest.raises(UploadError, match=r"^srdf: bad-stow\.srdf: group_state 'stowed': no "
                                          r"joint 'wrist' in the robot") as err:
        install_model("bad-stow", urdf, files, srdf=bad)
    assert err.value.field == "srdf" and "bad-stow" not in known_models()
    assert np.array_equal(load_robot(install_model("stows", urdf, files, srdf=SRDF)).stowed,
                          load_robot("chaser").stowed)


def test_a_process_on_the_bus_finds_it_by_name_and_only_by_name(uploads, monkeypatch):
    urdf, files = chaser_upload()
    install_model("chaser-copy", urdf, files)
    monkeypatch.setattr(_catalog, "_catalog", Catalog(paths=False))
    assert resolve_urdf("chaser-copy") == (uploads / "chaser-copy" / "chaser-copy.urdf").resolve()
    with pytest.raises(_loader.RobotModelError, match="not a path"):
        resolve_urdf(str(uploads / "chaser-copy" / "chaser-copy.urdf"))


@pytest.mark.parametrize("name", ["../x", "/etc", "Chaser", "a b", "", ".hidden", "x" * 65])
def test_a_name_that_is_no_model_name_is_refused(uploads, name):
    urdf, files = chaser_upload()
    with pytest.raises(UploadError) as err:
        install_model(name, urdf, files)
    assert err.value.field == "name" and not err.value.conflict
    assert list(uploads.iterdir()) == []


def test_a_taken_name_is_a_conflict_and_the_model_stays_as_it_was(uploads):
    urdf, files = chaser_upload()
    with pytest.raises(UploadError) as err:
        install_model("chaser", urdf, files)  # models/ has it
    assert err.value.conflict and err.value.field == "name"
    install_model("mine", urdf, files)
    before = (uploads / "mine" / "mine.urdf").read_bytes()
    with pytest.raises(UploadError) as err:
        install_model("mine", urdf.replace('name="chaser"', 'name="other"'), files)
    assert err.value.conflict
    assert (uploads / "mine" / "mine.urdf").read_bytes() == before


@pytest.mark.parametrize("path", ["../evil.glb", "meshes/../../evil.glb", "/etc/passwd", "a\\b.glb",
                                  "meshes//x.glb", "./x.glb", "robot.urdf"])
def test_file_names_stay_inside_the_folder(uploads, path):
    urdf, files = chaser_upload()
    with pytest.raises(UploadError) as err:
        install_model("bad-files", urdf, {**files, path: b"x"})
    assert err.value.field == f"files.{path}"
    assert list(uploads.iterdir()) == []
    assert not (uploads.parent / "evil.glb").exists()


@pytest.mark.parametrize("ref", ["package://chaser/meshes/link1.glb", "/etc/passwd",
                                 "file:///etc/passwd", "../chaser/meshes/link1.glb",
                                 "meshes/missing.glb"])
def test_the_urdf_names_only_meshes_it_brings(uploads, ref):
    urdf, files = chaser_upload()
    with pytest.raises(UploadError, match="mesh") as err:
        install_model("bad-refs", urdf.replace("meshes/link1.glb", ref), files)
    assert err.value.field == "urdf"
    assert list(uploads.iterdir()) == []


@pytest.mark.parametrize("urdf, message", [
    ("not xml <", "not XML"),
    ("<sdf/>", "a URDF's is <robot>"),
    ('<robot name="r"><link name="base"/></robot>', "no frame 'probe'"),
])
def test_a_model_that_does_not_load_is_never_registered(uploads, urdf, message):
    with pytest.raises(UploadError, match=message) as err:
        install_model("broken", urdf, {})
    assert err.value.field == "urdf"
    assert str(uploads) not in err.value.message  # the staging folder is nobody's business
    assert list(uploads.iterdir()) == [] and "broken" not in known_models()


def test_what_the_layers_above_check_is_asked_of_the_staged_robot(uploads):
    """The API passes the collision world's construction: an SRDF naming a link the robot does
    not have is the SRDF's fault, and nothing is registered."""
    from services.collision import CollisionWorld

    urdf, files = chaser_upload()
    wrong = SRDF.replace('link1="link1"', 'link1="link9"', 1)
    assert wrong != SRDF
    with pytest.raises(UploadError, match="no link 'link9'") as err:
        install_model("typo", urdf, files, srdf=wrong, check=CollisionWorld)
    assert err.value.field == "srdf" and list(uploads.iterdir()) == []
