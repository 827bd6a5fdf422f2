"""32 (and 8, 16) samples per pixel: frustum-traced masks against Embree and geometry.

Tests that cast Embree rays carry the ``reference`` marker; those against the geometry itself
(the sample points on either side of an edge) and against other IZB frames need no Embree.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from conftest import shared_mesh_params
from geometry import DIAGONAL_GROUND_FACES, SQUARE_FACES, diagonal_ground, square, top_down_camera

import izbshadow as izb
import izbshadow.pipeline.pipeline as pipeline_module
from izbshadow import reference, scenes
from izbshadow.errors import IzbOverflowWarning
from izbshadow.result import popcount32

pytestmark = [pytest.mark.gl]

SIZE = 192


def _popcount(masks: np.ndarray) -> np.ndarray:
    return popcount32(masks)


def _compare(renderer, ps, settings, report_rate, label):
    res = renderer.render(ps.scene, ps.camera, ps.light, settings)
    ref = reference.visibility(ps.scene, res, ps.light)
    rep = reference.mismatch_report(res.visibility, ref, res.valid, spp=settings.spp)
    samples = max(rep["valid_pixels"] * settings.spp, 1)
    lit_error = np.abs(res.lit - _popcount(ref) / settings.spp)[res.valid]
    within = float(np.mean(lit_error <= 1 / settings.spp + 1e-6)) if lit_error.size else 1.0
    report_rate(
        f"{label}: agree {100 - rep['rate'] * 100:.3f} % of samples, "
        f"leaks {rep['leaks'] / samples * 100:.3f} %, "
        f"false shadows {rep['false_shadows'] / samples * 100:.3f} %, lit within 1/{settings.spp} on "
        f"{within * 100:.2f} % of valid px, overflow {res.counters['overflow']}"
    )
    return res, ref, rep, rep["leaks"] / samples, within


def _thin_edge_scene(angle_deg: float, offset: float):
    """Ground at y = 0 seen from straight above; one occluder edge at y = 6 (above the camera,
    out of its view) along the line x cos(a) + z sin(a) = offset; the light falls straight down."""
    a = np.radians(angle_deg)
    n = np.array([np.cos(a), np.sin(a)])
    t = np.array([-n[1], n[0]])
    p0 = offset * n
    big = 50.0
    occ = [p0 - big * t, p0 + big * t, p0 + big * n]  # the far side of the line: shadowed
    verts = np.vstack([square(20.0), [[x, 6.0, z] for x, z in occ]])
    scene = izb.Scene(verts, np.vstack([SQUARE_FACES, [[4, 5, 6]]]))
    return scene, top_down_camera(), izb.DirectionalLight((0, -1, 0)), n, offset


@pytest.mark.parametrize("mask_test", ["exact", "table"])
def test_thin_edge_shadows_exactly_the_samples_on_its_side(renderer, mask_test, report_rate) -> None:
    renderer.resize(48, 48)
    scene, cam, light, n, offset = _thin_edge_scene(angle_deg=27.0, offset=0.031)
    # Light texels a little larger than the pixel footprints: exact insertion fits 8 nodes.
    settings = izb.Settings(spp=32, light_resolution=32, cascades=1, insertion="exact", mask_test=mask_test)
    res = renderer.render(scene, cam, light, settings)
    pts = reference.sample_origins(res, settings.pattern)  # (H, W, 32, 3) local
    world = pts + res.origin
    signed = world[..., 0] * n[0] + world[..., 2] * n[1] - offset  # > 0: under the occluder
    expected_lit = signed < 0
    bits = (res.visibility[..., None] >> np.arange(32, dtype=np.uint32)) & 1
    got_lit = bits.astype(bool)
    clear = np.abs(signed) > 1e-4  # away from exact ties
    crossed = (expected_lit.any(-1) & ~expected_lit.all(-1)) & res.valid
    assert crossed.sum() >= 20, "the edge should cross a row of pixels"
    partial = (_popcount(res.visibility) > 0) & (_popcount(res.visibility) < 32)
    assert partial[crossed].mean() > 0.9
    wrong = (got_lit != expected_lit) & clear & res.valid[..., None]
    rate = wrong[crossed].mean()
    report_rate(
        f"thin edge, mask_test={mask_test}: {crossed.sum()} crossed px, "
        f"{rate * 100:.3f} % of their samples wrong"
    )
    assert not wrong[~crossed].any()  # fully lit / shadowed pixels exact
    if mask_test == "exact":
        assert not wrong.any()
    else:
        assert rate <= 0.02


def _specks_scene(count: int = 3000, size: float = 0.004, seed: int = 3) -> izb.Scene:
    """The ground of :func:`_thin_edge_scene` under ``count`` tiny triangles at y = 6, each
    about a third of a 48² pixel's footprint across: occluders that touch only part of it."""
    rng = np.random.default_rng(seed)
    verts = square(20.0).tolist()
    faces = SQUARE_FACES.tolist()
    for cx, cz in rng.uniform(-0.36, 0.36, size=(count, 2)):
        turn = rng.uniform(0, 2 * np.pi) + np.arange(3) * 2 * np.pi / 3
        faces.append([len(verts), len(verts) + 1, len(verts) + 2])
        verts += [[cx + size * np.cos(t), 6.0, cz + size * np.sin(t)] for t in turn]
    return izb.Scene(np.array(verts, float), np.array(faces))


@pytest.mark.reference
def test_approximate_insertion_covers_footprints_wider_than_the_raster_band(renderer, report_rate) -> None:
    """Footprints 4 x 4 texels under occluders smaller than they are: the paper's line of nodes
    along one axis leaves their sides uncovered (1,129 of 73,728 samples leaked when this was
    written); the lattice of rows covers them (66; 19 with footprints a texel wide, the
    edge-mask table's own error)."""
    renderer.resize(48, 48)
    scene = _specks_scene()
    cam = top_down_camera()
    light = izb.DirectionalLight((0, -1, 0))
    res = renderer.render(scene, cam, light, izb.Settings(spp=32, light_resolution=4 * 48, cascades=1))
    truth = reference.visibility(scene, res, light, 32)
    rep = reference.mismatch_report(res.visibility, truth, res.valid, spp=32)
    samples = rep["valid_pixels"] * 32
    report_rate(
        f"4x4-texel footprints under specks: {rep['leaks']} leaked and {rep['false_shadows']} "
        f"falsely shadowed samples of {samples}"
    )
    assert res.counters["overflow"] == 0 and rep["valid_pixels"] == 48 * 48
    assert rep["leaks"] <= 0.002 * samples


@pytest.mark.reference
@pytest.mark.parametrize("name", scenes.NAMES)
def test_exact_insertion_matches_embree(renderer, name, report_rate) -> None:
    renderer.resize(SIZE, SIZE)
    ps = scenes.get(name)
    # One frustum, light texels about twice the pixel footprint: exact insertion fits 8 nodes.
    settings = izb.Settings(spp=32, insertion="exact", cascades=1, light_resolution=SIZE // 2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IzbOverflowWarning)
        _, _, rep, _, within = _compare(renderer, ps, settings, report_rate, f"{name} exact")
    assert 1 - rep["rate"] >= 0.995
    if name in ("wires", "grass"):
        assert within >= 0.99


@pytest.mark.reference
@pytest.mark.parametrize("name", scenes.NAMES)
def test_approximate_insertion_leaks_little(renderer, name, report_rate) -> None:
    renderer.resize(SIZE, SIZE)
    ps = scenes.get(name)
    settings = izb.Settings(spp=32, insertion="approximate", light_resolution=SIZE)
    res, _, _, leak, within = _compare(renderer, ps, settings, report_rate, f"{name} approximate")
    assert leak <= 0.01
    assert res.counters["overflow"] == 0
    if name in ("wires", "grass"):
        assert within >= 0.99


@pytest.mark.reference
@pytest.mark.parametrize("path", shared_mesh_params(), ids=lambda p: getattr(p, "name", "none"))
def test_shared_mesh_exact_insertion_matches_embree(renderer, path, report_rate) -> None:
    renderer.resize(128, 128)
    ps = scenes.from_mesh_file(path)
    settings = izb.Settings(spp=32, insertion="exact", cascades=1, light_resolution=64)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IzbOverflowWarning)
        _, _, rep, _, _ = _compare(renderer, ps, settings, report_rate, f"{path.name} exact")
    assert 1 - rep["rate"] >= 0.995


@pytest.mark.reference
@pytest.mark.parametrize("spp", [8, 16])
def test_fewer_samples_match_embree(renderer, spp, report_rate) -> None:
    renderer.resize(128, 128)
    ps = scenes.get("wires")
    settings = izb.Settings(spp=spp, light_resolution=128)
    res, _, rep, _, _ = _compare(renderer, ps, settings, report_rate, f"wires {spp} spp")
    assert 1 - rep["rate"] >= 0.995
    assert res.visibility.max() <= (1 << spp) - 1
    assert renderer.sample_offsets.shape == (spp, 2)


def test_overflow_is_counted_and_warned(renderer, monkeypatch) -> None:
    """A node that found no slot (a bug: neither insertion overflows by construction) is
    counted and warned at the caller's line."""
    renderer.resize(64, 64)
    ps = scenes.get("sunset_city", triangles=5000)
    settings = izb.Settings(spp=32, insertion="exact", light_resolution=2048)
    assert renderer.render(ps.scene, ps.camera, ps.light, settings).counters["overflow"] == 0
    read = pipeline_module.read_counters
    monkeypatch.setattr(pipeline_module, "read_counters", lambda b: {**read(b), "overflow": 3})
    with pytest.warns(IzbOverflowWarning, match="did not fit") as caught:
        res = renderer.render(ps.scene, ps.camera, ps.light, settings)
    assert res.counters["overflow"] == 3
    # Reported at the caller's line, not somewhere inside the pipeline.
    assert [w.filename for w in caught] == [__file__]


def test_shading_uses_the_lit_fraction(renderer) -> None:
    renderer.resize(48, 48)
    scene, cam, light, _, _ = _thin_edge_scene(angle_deg=27.0, offset=0.031)
    res = renderer.render(scene, cam, light, izb.Settings(spp=32, light_resolution=256))
    partial = (res.lit > 0.2) & (res.lit < 0.8) & res.valid
    lit = (res.lit == 1) & res.valid
    dark = (res.lit == 0) & res.valid
    grey = res.color[..., 0]
    assert partial.any() and lit.any() and dark.any()
    assert grey[dark].max() < grey[partial].min() <= grey[partial].max() < grey[lit].min()


MULTI_SWITCHES = [
    {"zcull": False},
    {"node_removal": False},
    {"skip_unchanged_masks": False},
    {"pipelining": False},  # left to the device (off on a CPU): both ways
    {"pipelining": True},
    {"frustum_culling": False},
    {"plane_culling": False},
    {"nl_culling": False},
    {"counters": False},
]


@pytest.mark.parametrize("insertion", ["approximate", "exact"])
def test_switches_change_speed_not_mask(renderer, insertion) -> None:
    renderer.resize(96, 72)
    ps = scenes.get("hairball", triangles=10_000)
    base_settings = izb.Settings(spp=32, insertion=insertion, light_resolution=96)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IzbOverflowWarning)  # the same overflow every time
        base = renderer.render(ps.scene, ps.camera, ps.light, base_settings)
        for change in MULTI_SWITCHES:
            res = renderer.render(ps.scene, ps.camera, ps.light, base_settings.replace(**change))
            assert np.array_equal(res.visibility, base.visibility), change


# With exact insertion every texel a footprint touches lists it, in every frustum it reaches:
# where the cascades split, how fine the grids are (up to dozens of texels a pixel) and how far
# the raster dilates past exact coverage change the work, never the mask. Approximate
# insertion's few leaking samples depend on the grids by design.
EXACT_ONLY = [
    {"cascades": 1},
    {"cascades": 2},
    {"light_resolution": 20},
    {"light_resolution": 1024, "texels_per_pixel": None},
    {"dilation": 1.0},
]


@pytest.mark.reference
def test_exact_insertion_mask_is_independent_of_cascades_grids_and_dilation(renderer, report_rate) -> None:
    renderer.resize(192, 144)
    ps = scenes.get("wires")
    base_settings = izb.Settings(spp=32, insertion="exact", light_resolution=24)  # 4 cascades
    base = renderer.render(ps.scene, ps.camera, ps.light, base_settings)
    assert base.counters["overflow"] == 0
    truth = reference.visibility(ps.scene, base, ps.light)
    report_rate(
        f"exact insertion, 4 cascades: {reference.agreement(base.visibility, truth, base.valid, spp=32):.5f}"
    )
    for change in EXACT_ONLY:
        res = renderer.render(ps.scene, ps.camera, ps.light, base_settings.replace(**change))
        assert res.counters["overflow"] == 0, change
        assert np.array_equal(res.visibility, base.visibility), change


@pytest.mark.parametrize("spp", [1, 32])
def test_pixels_facing_away_off_the_grid_are_not_piled_onto_its_border(renderer, spp) -> None:
    """Without N.L culling, pixels facing away are listed too, but the grid is fitted to the
    lit samples: a wall facing away, off the grid, once went whole into one border texel (a
    list no finer grid shortens, so the loop-budget check raised). Their masks are never read,
    so they are left out, and the switch again changes the work only."""
    wall = [[3, 0, -6], [3, 0, 6], [3, 8, 6], [3, 8, -6]]
    scene = izb.Scene(np.vstack([square(3.0), wall]), np.vstack([SQUARE_FACES, [[4, 5, 6], [4, 6, 7]]]))
    cam = izb.Camera.look_at((-6, 2.5, 0), (3, 2, 0), fov_y=70)
    light = izb.DirectionalLight((-1, -1, 0.1))  # the wall's camera side faces away from it
    renderer.resize(128, 128)
    settings = izb.Settings(spp=spp, insertion="exact", mask_test="exact", cascades=1, light_resolution=16)
    culled = renderer.render(scene, cam, light, settings)
    listed = renderer.render(scene, cam, light, settings.replace(nl_culling=False))
    assert listed.counters["izb_nodes"] > culled.counters["izb_nodes"]
    assert listed.counters["max_list_length"] <= 2 * culled.counters["max_list_length"]
    assert np.array_equal(listed.visibility, culled.visibility)


@pytest.mark.reference
@pytest.mark.parametrize("spp", [8, 32])
def test_a_large_ray_offset_never_raises_the_sample_plane_past_the_camera(renderer, spp) -> None:
    """ray_offset is in pixel footprints, which grow with distance: on a far, grazing ground
    ray_offset=1 once lifted the plane the 8-32 samples lie on above the camera, the footprint
    went behind it and a point light's small, near occluder lost most of its shadow, silently
    (fuzz round 3). The origin now moves at most half-way to the camera's side."""
    small = [[2.827803, 0.387157, 2.100024], [1.907394, 0.904416, 1.455265], [2.35634, 0.666141, 1.542541]]
    scene = izb.Scene(
        np.vstack([diagonal_ground(500.0), small]), np.vstack([DIAGONAL_GROUND_FACES, [[4, 5, 6]]])
    )
    cam = izb.Camera.look_at((-4.59939, 1.069449, 2.584423), (0.462246, 0.871501, -0.016665), fov_y=32.7645)
    light = izb.PointLight((2.759329, 0.546973, 1.910471))  # 0.1 from the small triangle
    renderer.resize(64, 64)
    res = renderer.render(scene, cam, light, izb.Settings(spp=spp, ray_offset=1.0))
    truth = reference.visibility(scene, res, light)
    rate = reference.agreement(res.visibility, truth, res.valid, spp=spp)
    shadowed = ((_popcount(truth) < spp) & res.valid).sum()
    assert shadowed > 500  # the near occluder's shadow covers much of the ground
    assert rate >= 0.999


@pytest.mark.reference
def test_footprints_approximate_insertion_cannot_cover_are_counted(renderer) -> None:
    """Approximate insertion covers a band a dilation wide around nodes along the footprint's
    long axis; footprints wider than that (a light grid much finer than the pixels) are
    counted, so a leak it causes is never silent."""
    renderer.resize(96, 72)
    ps = scenes.get("wires")
    coarse_grid = renderer.render(ps.scene, ps.camera, ps.light, izb.Settings(spp=32, light_resolution=64))
    # Without the texels-per-pixel cap, which would widen this grid (see the next test).
    fine = izb.Settings(spp=32, light_resolution=2048, cascades=1, texels_per_pixel=None)
    fine_grid = renderer.render(ps.scene, ps.camera, ps.light, fine)
    exact_settings = fine.replace(insertion="exact", light_resolution=64)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IzbOverflowWarning)
        exact = renderer.render(ps.scene, ps.camera, ps.light, exact_settings)
    one = renderer.render(ps.scene, ps.camera, ps.light, izb.Settings(spp=1))
    assert fine_grid.counters["coarse_footprints"] > 0.5 * fine_grid.counters["valid_pixels"]
    assert coarse_grid.counters["coarse_footprints"] < 0.01 * coarse_grid.counters["valid_pixels"]
    assert exact.counters["coarse_footprints"] == 0 and one.counters["coarse_footprints"] == 0
    # What it warns of is real: the fine grid leaks where the coarse one does not.
    truth = reference.visibility(ps.scene, fine_grid, ps.light)
    rep = reference.mismatch_report(fine_grid.visibility, truth, fine_grid.valid, spp=32)
    assert rep["leaks"] > 0


@pytest.mark.reference
@pytest.mark.parametrize(
    "light",
    [
        izb.SpotLight(position=(0.0, 1e-5, 0.0), direction=(1.0, -0.05, 0.0), angle=170.0),
        izb.PointLight((0.0, 1e-5, 0.0)),
        izb.PointLight((0.0, 1e-9, 0.0)),
    ],
    ids=["spot", "point", "point-1e-9"],
)
def test_a_light_on_the_ground_gives_huge_footprints_a_bounded_lattice(renderer, light, report_rate) -> None:
    """A light a hair above the ground sees the pixels at its foot over 10^5 of its texels a
    side and more (its downward cube face: every ground footprint). Approximate insertion counts
    such a footprint's lattice in floats, where an int product of rows and columns could wrap
    into a loop of billions of nodes (llvmpipe's float-to-int conversion saturates, so this
    guards the GLSL against drivers that wrap): the frame ends, within budget, and agrees with
    Embree."""
    wall = [[0.4, 0.0, -0.5], [0.4, 0.0, 0.5], [0.4, 0.3, 0.0]]
    scene = izb.Scene(
        np.vstack([diagonal_ground(20.0), wall]), np.vstack([DIAGONAL_GROUND_FACES, [[4, 5, 6]]])
    )
    cam = izb.Camera.look_at((-1.0, 2.5, 0.0), (0.2, 0.0, 0.0), fov_y=60)
    renderer.resize(96, 96)
    res = renderer.render(scene, cam, light, izb.Settings(spp=32))
    truth = reference.visibility(scene, res, light)
    rate = reference.agreement(res.visibility, truth, res.valid, spp=32)
    shadowed = ((_popcount(truth) < 32) & res.valid).sum()
    report_rate(f"{type(light).__name__} on the ground: agree {rate * 100:.3f} %, shadowed px {shadowed}")
    assert shadowed > 200  # the wall-like triangle's shadow lies on the ground behind it
    assert res.counters["overflow"] == 0 and res.counters["coarse_footprints"] > 0
    assert rate >= 0.995


# A 2048² grid over a 96x72 image spends ~600 texels per pixel: every footprint spans more
# texels than approximate insertion's nodes cover, and shadows leak. ``texels_per_pixel``
# (default 16) widens such a frustum about its samples: footprints a few texels wide again,
# fewer leaks, and exact insertion overflows far less.
FINE_GRID = izb.Settings(spp=32, light_resolution=2048, cascades=1)


@pytest.mark.reference
def test_a_grid_finer_than_its_pixels_is_widened_to_texels_per_pixel(renderer, report_rate) -> None:
    renderer.resize(96, 72)
    ps = scenes.get("wires")
    fine = FINE_GRID
    raw = renderer.render(ps.scene, ps.camera, ps.light, fine.replace(texels_per_pixel=None))
    capped = renderer.render(ps.scene, ps.camera, ps.light, fine)
    rates = {}
    for label, res in (("uncapped", raw), ("capped", capped)):
        truth = reference.visibility(ps.scene, res, ps.light)
        rates[label] = reference.agreement(res.visibility, truth, res.valid, spp=32)
        coarse = res.counters["coarse_footprints"] / res.counters["valid_pixels"]
        report_rate(
            f"2048² over 96x72, {label}: agree {rates[label] * 100:.3f} %, coarse {coarse * 100:.1f} %"
        )
    assert raw.counters["coarse_footprints"] > 0.5 * raw.counters["valid_pixels"]
    assert capped.counters["coarse_footprints"] < 0.1 * capped.counters["valid_pixels"]
    assert capped.frusta[0].half_extent.min() > 4 * raw.frusta[0].half_extent.min()
    assert rates["capped"] >= 0.999 and rates["capped"] > rates["uncapped"]


@pytest.mark.reference
def test_exact_insertion_over_a_fine_grid_lists_every_texel(renderer, report_rate) -> None:
    """Exact insertion lists every texel a footprint touches, however many: over the fine grid
    (about 20 texels a pixel side, unwidened) nothing overflows, the mask agrees with Embree,
    and widening the grid to 16 texels a pixel only saves nodes."""
    renderer.resize(96, 72)
    ps = scenes.get("wires")
    fine = FINE_GRID.replace(insertion="exact")
    exact = {}
    for label, cap in (("uncapped", None), ("capped", 16.0)):
        res = renderer.render(ps.scene, ps.camera, ps.light, fine.replace(texels_per_pixel=cap))
        truth = reference.visibility(ps.scene, res, ps.light)
        rate = reference.agreement(res.visibility, truth, res.valid, spp=32)
        exact[label] = (rate, res.counters["izb_nodes"])
        report_rate(f"exact insertion, {label}: agree {rate:.3%}, {res.counters['izb_nodes']:,} nodes")
        assert res.counters["overflow"] == 0
        assert rate >= 0.9995
    assert exact["capped"][1] < exact["uncapped"][1]


def test_one_sample_per_pixel_ignores_texels_per_pixel(renderer) -> None:
    """1 spp ignores the cap: its masks are exact over any grid."""
    renderer.resize(96, 72)
    ps = scenes.get("wires")
    one = izb.Settings(light_resolution=2048, cascades=1)
    a = renderer.render(ps.scene, ps.camera, ps.light, one)
    b = renderer.render(ps.scene, ps.camera, ps.light, one.replace(texels_per_pixel=None))
    assert np.array_equal(a.visibility, b.visibility)
    assert np.allclose(a.frusta[0].half_extent, b.frusta[0].half_extent)
