"""Property tests (hypothesis, few examples, derandomised): random small scenes, cameras and
lights agree with Embree (``reference``), and adding a triangle never turns a shadowed sample
lit (no Embree needed)."""

from __future__ import annotations

import numpy as np
import pytest
from geometry import square

import izbshadow as izb
from izbshadow import reference

hypothesis = pytest.importorskip("hypothesis")
st = hypothesis.strategies
pytestmark = [pytest.mark.gl]

PROPERTY = hypothesis.settings(
    max_examples=10, deadline=None, derandomize=True, suppress_health_check=list(hypothesis.HealthCheck)
)
GROUND = square(6.0)
# Two small triangles far outside every view pin the scene's bounding box, so its origin (and
# with it every pixel's scene-local position) stays put when a triangle is added.
ANCHORS = np.array([[-9, 0, -9], [-8.9, 0, -9], [-9, 0.1, -9], [9, 9, 9], [8.9, 9, 9], [9, 8.9, 9]], float)


@st.composite
def worlds(draw):
    """A ground plane with 1-8 random triangles above it, a camera and a light."""
    count = draw(st.integers(1, 8))
    rng = np.random.default_rng(draw(st.integers(0, 2**31 - 1)))
    centres = rng.uniform([-3, 0.5, -3], [3, 3.5, 3], (count, 1, 3))
    tris = np.clip(centres + rng.normal(0, 1.0, (count, 3, 3)), [-8.5, 0.1, -8.5], [8.5, 8.5, 8.5])
    verts = np.vstack([GROUND, ANCHORS, tris.reshape(-1, 3)])
    faces = np.vstack(
        [[[0, 2, 1], [0, 3, 2], [4, 5, 6], [7, 8, 9]], 10 + np.arange(3 * count).reshape(-1, 3)]
    )
    azimuth = draw(st.floats(0, 2 * np.pi))
    elevation = draw(st.floats(0.35, 1.2))
    eye = 11 * np.array(
        [np.cos(elevation) * np.cos(azimuth), np.sin(elevation), np.cos(elevation) * np.sin(azimuth)]
    )
    camera = izb.Camera.look_at(eye, (0, 0.5, 0), fov_y=draw(st.floats(30, 70)))
    if draw(st.booleans()):
        sun_az, sun_el = draw(st.floats(0, 2 * np.pi)), draw(st.floats(0.3, 1.5))
        light = izb.DirectionalLight(
            -np.array([np.cos(sun_el) * np.cos(sun_az), np.sin(sun_el), np.cos(sun_el) * np.sin(sun_az)])
        )
    else:
        light = izb.PointLight(rng.uniform([-4, 4.5, -4], [4, 8, 4]))
    return verts, faces, camera, light


@pytest.mark.reference
@PROPERTY
@hypothesis.given(world=worlds(), spp=st.sampled_from([1, 32]))
def test_random_worlds_match_embree(session_renderer, world, spp) -> None:
    verts, faces, camera, light = world
    scene = izb.Scene(verts, faces)
    session_renderer.resize(64, 48)
    settings = (
        izb.Settings(spp=32, insertion="exact", cascades=1, light_resolution=32)
        if spp > 1
        else izb.Settings(light_resolution=128)
    )
    res = session_renderer.render(scene, camera, light, settings)
    truth = reference.visibility(scene, res, light)
    assert reference.agreement(res.visibility, truth, res.valid, spp=spp) >= (0.999 if spp == 1 else 0.995)


@PROPERTY
@hypothesis.given(world=worlds(), extra=st.integers(0, 2**31 - 1), spp=st.sampled_from([1, 32]))
def test_adding_a_triangle_never_lights_a_shadowed_sample(session_renderer, world, extra, spp) -> None:
    verts, faces, camera, light = world
    rng = np.random.default_rng(extra)
    tri = rng.uniform([-3, 0.5, -3], [3, 3.5, 3]) + rng.normal(0, 1.0, (3, 3))
    tri = np.clip(tri, [-8.5, 0.1, -8.5], [8.5, 8.5, 8.5])  # inside the anchors' box
    hypothesis.assume(np.linalg.norm(np.cross(tri[1] - tri[0], tri[2] - tri[0])) > 1e-3)
    settings = izb.Settings(spp=spp, light_resolution=128)
    session_renderer.resize(64, 48)
    before = session_renderer.render(izb.Scene(verts, faces), camera, light, settings)
    more = izb.Scene(np.vstack([verts, tri]), np.vstack([faces, [len(verts) + np.arange(3)]]))
    after = session_renderer.render(more, camera, light, settings)
    # Pixels that still see the same surface point test the very same samples.
    same = np.all(np.nan_to_num(before.position_local) == np.nan_to_num(after.position_local), axis=-1)
    assert np.array_equal(before.origin, after.origin)
    same &= before.valid & after.valid
    assert same.mean() > 0.3
    newly_lit = after.visibility & ~before.visibility
    assert not newly_lit[same].any()
