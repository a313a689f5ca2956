"""The viewer's scene on a real viser server: the coverage region drawn as a point cloud at the
target's pose, its colours replaced as the looks at the play head change, the points sent once."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import viser

from services.coverage.colours import UNSEEN, looks_colours
from services.geometry import matrix_to_wxyz
from services.viewer import model as vm
from services.viewer.scene import SceneDriver
from tests.support.coverage_updates import short_paper_coverage
from tests.support.system import free_port
from tests.support.viewer import ManualClock, feed

pytestmark = pytest.mark.system  # a viser server: a socket of its own


def test_the_scene_colours_the_face_by_looks(paper_spec):
    result, plan, updates, messages = short_paper_coverage(paper_spec)
    model = vm.ViewerModel(clock=ManualClock())
    feed(model, messages, result.spec.id)
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        scene = SceneDriver(server.scene)
        drawn = []
        for t in (0.0, updates[10].t, updates[-1].t):
            model.control("seek", t)
            f = model.frame()
            region, colours = model.coverage(f.coverage[0], f.t)
            scene.draw_coverage(region, colours, f.target_position, f.target_rotation)
            drawn.append((scene.coverage, np.array(scene.coverage.colors)))
        handle = scene.coverage
        assert all(h is handle for h, _ in drawn)  # one cloud: only its colours sent again
        assert np.allclose(handle.points, region.points, atol=1e-7)
        assert np.allclose(handle.position, plan.target.pose.position)
        assert np.allclose(handle.wxyz, matrix_to_wxyz(plan.target.pose.matrix()))
        assert handle.visible and handle.point_size == pytest.approx(0.005)
        first, middle, last = (c for _, c in drawn)
        assert (first == UNSEEN).all()  # nothing looked at yet: the face's grey
        assert np.array_equal(last, looks_colours(result.coverage.looks))
        seen = result.coverage.looks > 0
        assert (last[~seen] == UNSEEN).all() and not (last[seen] == UNSEEN).all(axis=1).any()
        assert 0 < (middle != UNSEEN).any(axis=1).sum() < seen.sum()
        # The target moved: the cloud goes with it.
        rotation = pin.utils.rotate("z", 0.3) @ plan.target.pose.matrix()
        scene.draw_coverage(region, None, (1.0, 2.0, 3.0), rotation)
        assert np.allclose(handle.position, (1.0, 2.0, 3.0))
        assert np.allclose(handle.wxyz, matrix_to_wxyz(rotation))
        scene.draw_coverage(None, None, None, None)
        assert not handle.visible
    finally:
        server.stop()
