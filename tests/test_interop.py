"""pyrender interop: the same scene through Scene.from_pyrender, IZB against Embree, and
pyrender's own shadow mapping compared."""

from __future__ import annotations

import numpy as np
import pytest

import izbshadow as izb
from izbshadow import reference

pytestmark = [pytest.mark.gl, pytest.mark.reference]
pytest.importorskip("pyrender")


def _pyrender_scene():
    import trimesh

    from izbshadow.interop.pyrender import import_pyrender

    pyrender = import_pyrender()
    pr = pyrender.Scene()
    ground = trimesh.creation.box((10, 0.1, 10))
    ground.apply_translation((0, -0.05, 0))
    pr.add(pyrender.Mesh.from_trimesh(ground, smooth=False))
    for x, z in ((-1.5, 0.5), (1.5, -0.5)):
        pose = np.eye(4)
        pose[:3, 3] = (x, 1.5, z)
        pr.add(pyrender.Mesh.from_trimesh(trimesh.creation.icosphere(2, radius=0.8), smooth=False), pose=pose)
    pr.add(
        pyrender.PerspectiveCamera(yfov=np.radians(45)),
        pose=np.linalg.inv(izb.Camera.look_at((0, 6, 8), (0, 0.5, 0)).view),
    )
    pr.add(
        pyrender.DirectionalLight(color=np.ones(3), intensity=3.0),
        pose=np.linalg.inv(izb.Camera.look_at((3, 8, 2), (0, 0, 0)).view),
    )
    return pr


def test_from_pyrender_matches_embree_and_pyrender_is_compared(renderer, report_rate) -> None:
    from izbshadow.interop.pyrender import view_from_pyrender

    pr = _pyrender_scene()
    scene = izb.Scene.from_pyrender(pr)
    camera, light = view_from_pyrender(pr)
    assert scene.triangle_count == 12 + 2 * 320
    assert np.allclose(camera.eye, (0, 6, 8)) and isinstance(light, izb.DirectionalLight)
    renderer.resize(128, 96)
    res = renderer.render(scene, camera, light, izb.Settings(light_resolution=256))
    truth = reference.visibility(scene, res, light)
    izb_rate = reference.agreement(res.visibility, truth, res.valid)
    pyr = renderer.render(scene, camera, light, izb.Settings(method="pyrender"))
    pyr_rate = reference.agreement(pyr.visibility, truth, pyr.valid)
    report_rate(f"IZB {izb_rate * 100:.3f} %, pyrender shadow mapping {pyr_rate * 100:.3f} % of valid px")
    assert izb_rate >= 0.999
    assert pyr.settings.method == "pyrender" and "pyrender" in pyr.timings_ms
    assert 0.9 < pyr_rate <= 1.0  # pyrender's shadows are there, roughly right
    shadowed = (truth == 0) & res.valid
    assert (pyr.lit[shadowed] < 0.5).mean() > 0.8
