"""A dataset spec's ``scale`` scales the bare mesh: one ground plane, a camera framed for the
scaled size, and ``scale`` recorded in the index's scene params. No GL needed."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest
from geometry import TETRAHEDRON_OBJ

from izbshadow.dataset import load_spec
from izbshadow.dataset.frames import SceneCache, build_scene, render_frame
from izbshadow.dataset.spec import SceneEntry
from izbshadow.scenes import from_mesh_file


@pytest.fixture
def tetra(tmp_path):
    path = tmp_path / "tetra.obj"
    path.write_text(TETRAHEDRON_OBJ)
    return path


def _distance(camera) -> float:
    return float(np.linalg.norm(np.asarray(camera.eye) - np.asarray(camera.target)))


def test_scale_one_matches_from_mesh_file(tetra) -> None:
    ps = build_scene(SceneEntry(mesh=tetra, scale=1.0))
    plain = from_mesh_file(tetra)
    assert ps.scene.triangle_count == plain.scene.triangle_count == 12  # 4 + an 8-triangle ground
    np.testing.assert_array_equal(ps.scene.vertices, plain.scene.vertices)
    np.testing.assert_allclose(ps.camera.eye, plain.camera.eye)
    assert ps.params["scale"] == 1.0 and ps.params["path"] == str(tetra)


@pytest.mark.parametrize("scale", [10.0, 0.25])
def test_scale_keeps_one_ground_and_scales_the_camera(tetra, scale) -> None:
    one = build_scene(SceneEntry(mesh=tetra, scale=1.0))
    big = build_scene(SceneEntry(mesh=tetra, scale=scale))
    assert big.scene.triangle_count == one.scene.triangle_count
    assert _distance(big.camera) == pytest.approx(scale * _distance(one.camera), rel=0.01)
    np.testing.assert_allclose(big.camera.target, scale * np.asarray(one.camera.target), rtol=0.01)
    np.testing.assert_allclose(big.scene.bounds, scale * one.scene.bounds, rtol=1e-9, atol=1e-12)
    assert big.params["scale"] == scale
    assert big.name == one.name == "tetra.obj"


def test_index_params_record_scale(tmp_path, tetra) -> None:
    spec = load_spec(
        {
            "seed": 1,
            "frames": 1,
            "output": {"dir": str(tmp_path / "out"), "exr": False},
            "render": {"size": [8, 8], "spp": 1, "methods": ["izb"]},
            "scenes": [{"mesh": str(tetra), "scale": 10.0}],
        },
        base_dir=tmp_path,
    )

    class FakeRenderer:
        def render(self, scene, camera, light, settings):
            self.scene = scene
            return SimpleNamespace(
                color=np.zeros((8, 8, 3), np.float32),
                counters={},
                timings_ms={},
                clock={},
                settings=settings.for_image(8, 8, "gpu"),
            )

    fake = FakeRenderer()
    (record,) = render_frame(fake, spec, 0, SceneCache())
    assert fake.scene.triangle_count == 12
    params = json.loads(json.dumps(record))["scene"]["params"]
    assert params["scale"] == 10.0
    assert params["path"] == str(tetra)
