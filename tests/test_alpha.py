"""Alpha-tested casters in the IZB: against the alpha-aware Embree reference at 1 and 32 spp,
every switch and light walk leaving the masks unchanged, and the camera seeing through cut-outs.

The scene: a few alpha-tested cards (quads) of different textures, wrap modes and windings,
tilted over a ground plane (tests/geometry.py's cards_scene)."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest
from geometry import cards_scene

import izbshadow as izb
from izbshadow import reference
from izbshadow.materials import Material

pytestmark = pytest.mark.gl

LIGHTS = {
    "sun": izb.DirectionalLight((0.35, -1.0, 0.25)),
    "spot": izb.SpotLight(position=(1.5, 5.0, 1.0), direction=(-1.5, -5.0, -1.0), angle=80.0),
    "point": izb.PointLight(position=(-1.0, 4.5, 0.5)),
}
CAMERA = izb.Camera.look_at((0.0, 4.5, 6.0), (0.0, 0.3, 0.0), fov_y=45.0)


@pytest.fixture(scope="module")
def scene() -> izb.Scene:
    return cards_scene()


def _disagreement(a: np.ndarray, b: np.ndarray, valid: np.ndarray, spp: int) -> float:
    return 1.0 - reference.agreement(a, b, valid, spp)


@pytest.mark.reference
@pytest.mark.filterwarnings("ignore::izbshadow.errors.IzbOverflowWarning")
@pytest.mark.parametrize("spp", [1, 32])
@pytest.mark.parametrize("light_name", list(LIGHTS))
@pytest.mark.parametrize("size", [(64, 48), (256, 192)])
def test_alpha_cards_agree_with_the_alpha_aware_reference(
    renderer, scene, report_rate, spp, light_name, size
):
    light = LIGHTS[light_name]
    renderer.resize(*size)
    # Exact insertion over a grid of about a texel per pixel keeps overflowing nodes few.
    settings = (
        izb.Settings(spp=spp, insertion="exact", light_resolution=size[0] // 4) if spp > 1 else izb.Settings()
    )
    res = renderer.render(scene, CAMERA, light, settings)
    expected = reference.visibility(scene, res, light)
    rate = reference.agreement(res.visibility, expected, res.valid, spp)
    # The same geometry with alpha ignored, against the same truth: the tests can tell.
    opaque = renderer.render(scene.with_opaque_materials(), CAMERA, light, settings)
    both = res.valid & opaque.valid
    ignored = _disagreement(opaque.visibility, expected, both, spp)
    report_rate(f"{rate:.4%} agree ({res.valid.sum()} valid pixels); alpha ignored: {ignored:.2%} disagree")
    assert rate >= (0.999 if spp == 1 else 0.995)
    assert ignored >= 0.05


@pytest.mark.reference
@pytest.mark.filterwarnings("ignore::izbshadow.errors.IzbOverflowWarning")
@pytest.mark.parametrize("spp", [1, 32])
@pytest.mark.parametrize("name", ["foliage", "fence"])
@pytest.mark.parametrize("size", [(64, 48), (256, 192)])
def test_foliage_and_fence_agree_with_the_alpha_aware_reference(renderer, report_rate, name, spp, size):
    from izbshadow import scenes

    ps = scenes.get(name, triangles=4000)
    renderer.resize(*size)
    settings = (
        izb.Settings(spp=spp, insertion="exact", light_resolution=size[0] // 4) if spp > 1 else izb.Settings()
    )
    res = renderer.render(ps.scene, ps.camera, ps.light, settings)
    embree = reference.EmbreeScene(ps.scene)
    expected = reference.visibility(ps.scene, res, ps.light, embree=embree)
    rate = reference.agreement(res.visibility, expected, res.valid, spp)
    opaque = renderer.render(ps.scene.with_opaque_materials(), ps.camera, ps.light, settings)
    ignored = _disagreement(opaque.visibility, expected, res.valid & opaque.valid, spp)
    report_rate(f"{rate:.4%} agree ({res.valid.sum()} valid pixels); alpha ignored: {ignored:.2%} disagree")
    assert rate >= (0.999 if spp == 1 else 0.995)
    assert ignored >= 0.05


WALKS = [
    {"light_walk": "raster", "cascades": 1},
    {"light_walk": "raster", "cascades": 4},
    {"light_walk": "compute", "cascades": 1},
    {"light_walk": "hybrid", "cascades": 1},
]
SWITCHES = ["node_removal", "skip_unchanged_masks", "pipelining", "zcull", "plane_culling", "frustum_culling"]


def _digest(a: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()[:16]


# 32 spp with exact insertion over a grid coarse enough that no pixel's nodes overflow: which
# nodes overflow would depend on the walk, and the masks would move with it.
@pytest.mark.parametrize(("spp", "light_name"), [(1, "sun"), (1, "point"), (32, "sun"), (32, "spot")])
def test_walks_and_switches_leave_alpha_masks_unchanged(renderer, scene, spp, light_name):
    light = LIGHTS[light_name]
    renderer.resize(96, 72)
    fixed = {"spp": spp, "insertion": "exact", "light_resolution": 32} if spp > 1 else {}
    walks = WALKS if spp == 1 else [w for w in WALKS if w["cascades"] == 1]
    base = renderer.render(scene, CAMERA, light, izb.Settings(**fixed, **walks[0]))
    assert base.counters["overflow"] == 0
    assert 0.05 < 1.0 - base.lit[base.valid].mean() < 0.9  # there are shadows to move
    variants = [izb.Settings(**fixed, **walk) for walk in walks[1:]]
    variants += [izb.Settings(**fixed, **{name: False}) for name in SWITCHES]  # type: ignore[arg-type]
    variants.append(izb.Settings(**fixed, pipelining=True))  # left to the device: off on a CPU
    moved = {}
    for settings in variants:
        res = renderer.render(scene, CAMERA, light, settings)
        if _digest(res.visibility) != _digest(base.visibility):
            moved[repr(settings)] = int(np.count_nonzero(res.visibility != base.visibility))
    assert not moved
    # The speed-of-light pass runs the recorded tests one a thread, alpha test included.
    sol = renderer.speed_of_light(scene, CAMERA, light, izb.Settings(**fixed), repeats=1)
    assert sol["mask_mismatches"] == 0


def test_the_camera_sees_through_cutouts(renderer, scene):
    renderer.resize(128, 96)
    res = renderer.render(scene, CAMERA, LIGHTS["sun"], izb.Settings())
    opaque = renderer.render(scene.with_opaque_materials(), CAMERA, LIGHTS["sun"], izb.Settings())
    on_ground = np.abs(res.position[..., 1]) < 1e-4
    on_ground_opaque = np.abs(opaque.position[..., 1]) < 1e-4
    # Where the opaque cards hide the ground, the alpha-tested ones show it through their holes.
    revealed = on_ground & ~on_ground_opaque
    hidden = ~on_ground & ~on_ground_opaque & opaque.valid
    print(f"{revealed.sum()} of {hidden.sum() + revealed.sum()} card pixels show the ground")
    assert 0.2 < revealed.sum() / (hidden.sum() + revealed.sum()) < 0.8


@pytest.mark.reference
def test_camera_cutouts_match_embree_primary_rays(renderer, scene):
    """The pixel centres' nearest alpha-passing hits (Embree) are the surfaces the G-buffer saw."""
    renderer.resize(128, 96)
    res = renderer.render(scene, CAMERA, LIGHTS["sun"], izb.Settings())
    from izbshadow.camera import pixel_ray_steps

    h, w = res.visibility.shape
    base, dx, dy = pixel_ray_steps(np.asarray(res.view), np.asarray(res.proj), w, h)
    ys, xs = np.mgrid[0:h, 0:w] + 0.5
    dirs = (base + xs[..., None] * dx + ys[..., None] * dy).reshape(-1, 3)
    eye = np.linalg.inv(np.asarray(res.view))[:3, 3] - scene.origin
    embree = reference.EmbreeScene(scene)
    t, index, _ = embree.intersect(np.broadcast_to(eye, dirs.shape), dirs)
    seen = (index >= 0).reshape(h, w)
    gpu_seen = np.isfinite(res.position[..., 0])
    points = eye + dirs * np.where(np.isfinite(t), t, 0.0)[:, None]
    match = np.linalg.norm(points.reshape(h, w, 3) - res.position_local, axis=-1) < 1e-3 * scene.diagonal
    agree = np.mean((seen == gpu_seen) & (~seen | match))
    print(f"primary visibility: {agree:.4%} of pixels see the same surface point")
    assert agree >= 0.995


def test_single_sided_back_faces_are_not_seen(renderer):
    ground = np.array([[-2, 0, -2], [2, 0, -2], [2, 0, 2], [-2, 0, 2]], float)
    lid = ground + np.array([0.0, 1.0, 0.0])
    verts = np.vstack([ground, lid])
    # The lid faces down (-y): the camera above sees its back.
    faces = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7]])
    camera = izb.Camera.look_at((0, 5, 0.5), (0, 0, 0), fov_y=40)
    light = izb.DirectionalLight((0.1, -1, 0.1))
    renderer.resize(64, 64)
    for double_sided, expect_height in ((True, 1.0), (False, 0.0)):
        materials = [Material(name="ground"), Material(double_sided=double_sided, name="lid")]
        scene = izb.Scene(verts, faces, materials=materials, face_materials=[0, 0, 1, 1])
        res = renderer.render(scene, camera, light, izb.Settings())
        centre = res.position[32, 32]
        assert centre[1] == pytest.approx(expect_height, abs=1e-4)
        # Seen or not, the lid still casts its shadow.
        if not double_sided:
            assert res.lit[32, 32] == 0.0


def test_texture_less_mask_materials_cut_by_their_factor(renderer):
    ground = np.array([[-2, 0, -2], [2, 0, -2], [2, 0, 2], [-2, 0, 2]], float)
    verts = np.vstack([ground, ground * 0.5 + [0, 1, 0]])
    faces = np.array([[0, 2, 1], [0, 3, 2], [4, 6, 5], [4, 7, 6]])
    camera = izb.Camera.look_at((0, 3, 5), (0, 0, 0), fov_y=50)
    light = izb.DirectionalLight((0.0, -1.0, 0.0))
    renderer.resize(64, 48)
    shadowed = {}
    for alpha in (0.3, 0.7):
        card = Material(base_color=(1, 1, 1, alpha), alpha_mode="mask", alpha_cutoff=0.5, name="card")
        scene = izb.Scene(
            verts, faces, materials=[Material(name="ground"), card], face_materials=[0, 0, 1, 1]
        )
        res = renderer.render(scene, camera, light, izb.Settings())
        shadowed[alpha] = int((res.valid & (res.lit == 0)).sum())
    assert shadowed[0.3] == 0 and shadowed[0.7] > 50


def test_the_shadow_map_baseline_alpha_tests_its_depth_pass(renderer, scene):
    renderer.resize(128, 96)
    light = LIGHTS["sun"]
    izb_res = renderer.render(scene, CAMERA, light, izb.Settings())
    settings = izb.Settings(method="shadow_map", shadow_map_resolution=4096)
    with_alpha = renderer.render(scene, CAMERA, light, settings)
    opaque = renderer.render(scene.with_opaque_materials(), CAMERA, light, settings)
    valid = izb_res.valid & with_alpha.valid
    agree = np.mean((izb_res.lit[valid] > 0.5) == (with_alpha.lit[valid] > 0.5))
    agree_opaque = np.mean((izb_res.lit[valid] > 0.5) == (opaque.lit[valid] > 0.5))
    print(f"shadow map vs IZB: {agree:.2%} with alpha, {agree_opaque:.2%} with alpha ignored")
    assert agree >= 0.97 and agree_opaque < agree - 0.05


def test_pyrender_says_it_casts_alpha_tested_casters_as_opaque(renderer, scene):
    pytest.importorskip("pyrender")
    from izbshadow.errors import AlphaIgnoredWarning

    renderer.resize(64, 48)
    with pytest.warns(AlphaIgnoredWarning, match="opaque"):
        renderer.render(scene, CAMERA, LIGHTS["sun"], izb.Settings(method="pyrender"))


def test_a_texture_over_the_gls_size_names_itself_and_its_material(renderer, gl_context):
    from izbshadow.errors import IzbLimitError

    side = int(gl_context.ctx.info["GL_MAX_TEXTURE_SIZE"]) + 1
    wide = izb.Texture(np.zeros((1, side, 4), np.uint8), name="wide.png")
    quad = np.array([[-1, 0, -1], [1, 0, -1], [1, 0, 1], [-1, 0, 1]], float)
    uvs = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    material = Material(texture=wide, alpha_mode="mask", name="banner")
    scene = izb.Scene(quad, np.array([[0, 2, 1], [0, 3, 2]]), uvs=uvs, materials=[material])
    renderer.resize(32, 24)
    with pytest.raises(IzbLimitError, match=r"wide\.png.*banner.*GL_MAX_TEXTURE_SIZE"):
        renderer.render(scene, CAMERA, LIGHTS["sun"])
    # The renderer stays usable.
    renderer.render(cards_scene(cards=1), CAMERA, LIGHTS["sun"])
