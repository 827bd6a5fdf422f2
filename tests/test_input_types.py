"""Arguments of the wrong type end in an IzbValueError naming the fix, up front, or in a correct
result: never a ShaderCompileError, TypeError or AttributeError from deep inside a render."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from geometry import scaled

import izbshadow as izb
from izbshadow import scenes
from izbshadow.animation import Keyframe, frame_times, interpolate
from izbshadow.dataset import SpecError, load_spec
from izbshadow.errors import IzbValueError

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
CAMERA = izb.Camera.look_at((0, 5, 10), (0, 0, 0))
SUN = izb.DirectionalLight((0.3, -1, 0.2))


# -- Settings --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"spp": 8.0}, r"spp must be an integer.*write spp=8"),
        ({"spp": 32.0}, r"spp must be an integer"),
        ({"spp": True}, r"spp must be an integer"),
        ({"spp": "8"}, r"spp must be an integer"),
        ({"spp": np.float64(8)}, r"spp must be an integer"),
        ({"pcf": 3.0}, r"pcf must be an integer.*write pcf=3"),
        ({"pcf": "3"}, r"pcf must be an integer"),
        ({"light_resolution": 512.0}, r"light_resolution must be an integer.*write light_resolution=512"),
        ({"light_resolution": True}, r"light_resolution must be an integer"),
        ({"cascades": 2.0}, r"cascades must be an integer"),
        ({"cascades": False}, r"cascades must be an integer"),
        ({"shadow_map_resolution": 256.5}, r"shadow_map_resolution must be an integer"),
        ({"lut_resolution": 64}, r"lut_resolution must be .*write lut_resolution=\(64, 64\)"),
        ({"lut_resolution": np.int64(64)}, r"lut_resolution must be .*write lut_resolution=\(64, 64\)"),
        ({"lut_resolution": (64.0, 64)}, r"lut_resolution must be \(angles, distances\)"),
        ({"lut_resolution": (64, True)}, r"lut_resolution must be"),
        ({"lut_resolution": "ab"}, r"lut_resolution must be"),
        ({"lut_resolution": (64, 64, 64)}, r"lut_resolution must be"),
        ({"lut_resolution": np.full((2, 2), 64)}, r"lut_resolution must be"),
        ({"lut_resolution": (8, 64)}, r"lut_resolution must be .*\[16, 4096\]"),
        ({"ray_offset": "0.1"}, r"ray_offset must be a number.*write ray_offset=0.1"),
        ({"ray_offset": "abc"}, r"ray_offset must be a number"),
        ({"ray_offset": True}, r"ray_offset must be a number"),
        ({"ray_offset": None}, r"ray_offset must be a number"),
        ({"ambient": "0.1"}, r"ambient must be a number"),
        ({"dilation": "1"}, r"dilation must be a number"),
        ({"texels_per_pixel": "4"}, r"texels_per_pixel must be a number"),
        ({"texels_per_pixel": 0.5}, r"texels_per_pixel must be in \[1, 1e6\] or None"),
        ({"texels_per_pixel": float("inf")}, r"texels_per_pixel must be in"),
        ({"background": 0}, r"background must be 3 .*write background=\(0, 0, 0\)"),
        ({"background": "rgb"}, r"background must be 3"),
        ({"background": (0, 0)}, r"background must be 3"),
        ({"background": (0, "0", 0)}, r"background must be 3"),
        ({"background": (0, float("nan"), 0)}, r"background must be 3 finite"),
        ({"shadow_map_bias": 1}, r"shadow_map_bias must be \(constant, slope\)"),
        ({"shadow_map_bias": "12"}, r"shadow_map_bias must be"),
        ({"shadow_map_bias": (1, -2)}, r"shadow_map_bias must be .*>= 0"),
        ({"cascades": 2, "cascade_splits": ["0.5"]}, r"cascade_splits"),
        ({"zcull": 0}, r"zcull must be True or False"),
        ({"counters": "no"}, r"counters must be True or False"),
        ({"method": ["izb"]}, r"method must be one of"),
        ({"exact_texels": "quad"}, r"exact_texels must be one of"),
        ({"spp": 32, "exact_texels": "samples"}, r'exact_texels="samples" .*add insertion="exact"'),
        ({"sample_pattern": "ab"}, r"sample_pattern must be"),
        ({"spp": 8, "sample_pattern": [["0", "0"]] * 8}, r"sample_pattern must be"),
        ({"spp": 8, "sample_pattern": [[0, 0]] * 7 + [[0]]}, r"sample_pattern must be"),
    ],
    ids=lambda v: repr(v) if isinstance(v, dict) else None,
)
def test_settings_refuses_wrong_types_with_the_fix(changes, match) -> None:
    with pytest.raises(IzbValueError, match=match):
        izb.Settings(**changes)


@pytest.mark.parametrize(
    ("changes", "stored"),
    [
        ({"spp": np.int64(8)}, {"spp": 8}),
        ({"spp": np.uint8(32)}, {"spp": 32}),
        ({"light_resolution": np.int64(512)}, {"light_resolution": 512}),
        ({"cascades": np.int32(2)}, {"cascades": 2}),
        ({"shadow_map_resolution": np.int16(256)}, {"shadow_map_resolution": 256}),
        ({"pcf": np.int64(3)}, {"pcf": 3}),
        ({"lut_resolution": [64, 64]}, {"lut_resolution": (64, 64)}),
        ({"lut_resolution": np.array([64, 128])}, {"lut_resolution": (64, 128)}),
        ({"shadow_map_bias": [1, 2]}, {"shadow_map_bias": (1.0, 2.0)}),
        ({"shadow_map_bias": np.array([0.5, 1.5])}, {"shadow_map_bias": (0.5, 1.5)}),
        ({"background": [0, 1, 0]}, {"background": (0.0, 1.0, 0.0)}),
        ({"background": np.array([0.1, 0.2, 0.3], np.float32)}, {"background": (0.1, 0.2, 0.3)}),
        ({"ray_offset": 0}, {"ray_offset": 0.0}),
        ({"ray_offset": np.float32(0.25)}, {"ray_offset": 0.25}),
        ({"ambient": 1}, {"ambient": 1.0}),
        ({"dilation": 1}, {"dilation": 1.0}),
        ({"texels_per_pixel": np.int64(2)}, {"texels_per_pixel": 2.0}),
        ({"zcull": np.bool_(False)}, {"zcull": False}),
        ({"cascades": 2, "cascade_splits": np.array([0.5])}, {"cascade_splits": (0.5,)}),
    ],
    ids=lambda v: repr(v) if isinstance(v, dict) else None,
)
def test_settings_converts_numpy_numbers_and_sequences(changes, stored) -> None:
    settings = izb.Settings(**changes)
    hash(settings)  # every field hashable: shader and table caches are keyed on them
    for name, value in stored.items():
        got = getattr(settings, name)
        assert got == pytest.approx(value) if isinstance(value, tuple) else got == value
        assert type(got) is type(value)
        if isinstance(got, tuple):
            assert all(type(v) is type(w) for v, w in zip(got, value, strict=True))
    assert settings == settings.replace()  # validating again is a no-op


def test_settings_defaults_are_unchanged() -> None:
    s = izb.Settings()
    assert (s.spp, s.lut_resolution, s.light_resolution, s.cascades, s.pcf) == (
        1,
        (1024, 1024),
        None,
        None,
        1,
    )
    assert s.light_walk is None  # cascades and the walk are chosen per device (device_defaults)
    assert s.for_image(1920, 1080, "gpu").light_resolution == 2048 == s.effective_shadow_map_resolution
    assert (s.shadow_map_bias, s.ray_offset, s.ambient, s.background) == ((1.0, 2.0), 0.1, 0.08, (0.0,) * 3)
    assert s.as_dict()["shadow_map_resolution"] is None and s.dilation is None


# -- renders with converted settings ------------------------------------------------------------


@pytest.mark.gl
@pytest.mark.parametrize(
    ("given", "canonical"),
    [
        ({"spp": np.int64(8)}, {"spp": 8}),
        ({"spp": 8, "lut_resolution": [64, 64]}, {"spp": 8, "lut_resolution": (64, 64)}),
        ({"method": "shadow_map", "pcf": np.int64(3)}, {"method": "shadow_map", "pcf": 3}),
        ({"light_resolution": np.int64(128), "background": [0, 0, 1]}, {"background": (0.0, 0.0, 1.0)}),
    ],
    ids=["spp-int64", "lut-list", "pcf-int64", "light-res-int64-background-list"],
)
def test_converted_settings_render_like_their_canonical_form(renderer, given, canonical) -> None:
    renderer.resize(48, 32)
    ps = scenes.get("wires", triangles=500)
    base = {"light_resolution": 128, "cascades": 1}
    got = renderer.render(ps.scene, ps.camera, ps.light, izb.Settings(**{**base, **given}))
    want = renderer.render(ps.scene, ps.camera, ps.light, izb.Settings(**{**base, **canonical}))
    assert np.array_equal(got.visibility, want.visibility)
    assert np.array_equal(got.color, want.color)


# -- speed_of_light checks its inputs as render() does -----------------------------------------


@pytest.mark.gl
@pytest.mark.parametrize("bad", ["scene", "camera", "light"])
def test_speed_of_light_refuses_bad_inputs_like_render(renderer, bad) -> None:
    renderer.resize(32, 32)
    ps = scenes.get("wires", triangles=500)
    args = {"scene": ps.scene, "camera": ps.camera, "light": ps.light}
    args[bad] = "not a " + bad
    with pytest.raises(IzbValueError, match=f"{bad} must be"):
        renderer.render(args["scene"], args["camera"], args["light"])
    with pytest.raises(IzbValueError, match=f"{bad} must be"):
        renderer.speed_of_light(args["scene"], args["camera"], args["light"], repeats=1)


@pytest.mark.gl
def test_speed_of_light_refuses_bad_settings_like_render(renderer) -> None:
    renderer.resize(32, 32)
    ps = scenes.get("wires", triangles=500)
    with pytest.raises(IzbValueError, match="settings must be"):
        renderer.speed_of_light(ps.scene, ps.camera, ps.light, "spp=8", repeats=1)  # type: ignore[arg-type]


def test_speed_of_light_refuses_a_non_scene(renderer) -> None:
    ps = scenes.get("wires", triangles=500)
    with pytest.raises(IzbValueError, match=r"scene must be an izbshadow\.Scene"):
        renderer.speed_of_light("wires", ps.camera, ps.light, repeats=1)  # type: ignore[arg-type]


# -- animation --------------------------------------------------------------------------------


def _keys() -> list[Keyframe]:
    return [Keyframe(0.0, CAMERA, SUN), Keyframe(1, CAMERA, izb.DirectionalLight((0.2, -1, 0.3)))]


@pytest.mark.parametrize(
    ("keyframes", "frames", "match"),
    [
        ([], 5, "at least one keyframe"),
        ((), 1, "at least one keyframe"),
        (None, 5, "list of Keyframe"),
        (5, 5, "list of Keyframe"),
        (iter([]), 5, "one-shot iterator"),
        (["key"], 5, r"keyframes\[0\] must be an izbshadow.animation.Keyframe"),
        ("keys", 5, r"keyframes\[0\] must be"),
        (_keys(), 0, "frames must be an integer >= 1"),
        (_keys(), -3, "frames must be an integer >= 1"),
        (_keys(), 2.5, "frames must be an integer >= 1"),
        (_keys(), 4.0, "frames must be an integer >= 1"),
        (_keys(), True, "frames must be an integer >= 1"),
        (_keys(), "5", "frames must be an integer >= 1"),
    ],
    ids=lambda v: repr(v)[:30],
)
def test_frame_times_refuses_bad_keyframes_and_counts(keyframes, frames, match) -> None:
    with pytest.raises(IzbValueError, match=match):
        frame_times(keyframes, frames)


def test_frame_times_takes_numpy_counts() -> None:
    assert np.allclose(frame_times(_keys(), np.int64(3)), [0.0, 0.5, 1.0])


def test_keyframe_times_are_stored_as_floats() -> None:
    assert _keys()[1].time == 1.0 and type(_keys()[1].time) is float


def test_interpolate_refuses_empty_keys() -> None:
    with pytest.raises(IzbValueError, match="at least one keyframe"):
        interpolate([], 0.0)


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (("0", CAMERA, SUN), "time must be a finite number"),
        ((float("nan"), CAMERA, SUN), "time must be a finite number"),
        ((True, CAMERA, SUN), "time must be a finite number"),
        ((0.0, "camera", SUN), "camera must be an izbshadow.Camera"),
        ((0.0, CAMERA, (0, -1, 0)), "light must be a DirectionalLight"),
    ],
    ids=["str-time", "nan-time", "bool-time", "camera", "light"],
)
def test_keyframe_refuses_wrong_types(args, match) -> None:
    with pytest.raises(IzbValueError, match=match):
        Keyframe(*args)


@pytest.mark.gl
@pytest.mark.parametrize(("keyframes", "frames"), [([], 5), (_keys(), 0)], ids=["no-keys", "no-frames"])
def test_render_sequence_refuses_before_rendering(renderer, keyframes, frames) -> None:
    renderer.resize(32, 32)
    scene = scenes.get("wires", triangles=500).scene
    with pytest.raises(IzbValueError, match=r"at least one keyframe|frames must be"):
        renderer.render_sequence(scene, keyframes, frames)  # the call itself, before any frame


# -- dataset specs ----------------------------------------------------------------------------


def _spec(tmp_path: Path, render: dict | None = None, **top: object) -> dict:
    return {
        "frames": 1,
        "output": {"dir": str(tmp_path / "out")},
        "render": {"size": [32, 32], **(render or {})},
        "scenes": [{"procedural": "wires", "params": {"triangles": 500}}],
        **top,
    }


def _keyframe(**changes: object) -> dict:
    key = {"time": 0, "eye": [0, 5, 9], "target": [0, 0, 0], "sun": [0, 40], **changes}
    return {"camera": {"keyframes": [key]}}


@pytest.mark.parametrize(
    ("render", "top", "match"),
    [
        ({"spp": 32.0}, {}, r"spp must be an integer.*write spp=32"),
        ({"spp": True}, {}, r"spp must be an integer"),
        ({"settings": {"pcf": 3.0}}, {}, r"pcf must be an integer"),
        ({"settings": {"light_resolution": 512.0}}, {}, r"light_resolution must be an integer"),
        ({"settings": {"lut_resolution": 64}}, {}, r"lut_resolution must be"),
        ({"settings": {"ray_offset": "0.1"}}, {}, r"ray_offset must be a number"),
        ({"settings": {"background": 0}}, {}, r"background must be 3"),
        ({"settings": {"shadow_map_bias": 1}}, {}, r"shadow_map_bias must be"),
        ({"settings": "spp = 8"}, {}, r"render.settings must be a table"),
        ({"size": [32.0, 32]}, {}, r"render.size must be"),
        ({"size": [True, 32]}, {}, r"render.size must be"),
        ({}, {"frames": True}, r"frames must be a positive integer"),
        ({}, {"frames": 2.0}, r"frames must be a positive integer"),
        ({}, {"seed": False}, r"seed must be a non-negative integer"),
        ({}, {"light": {"elevation": [True, 40]}}, r"light.elevation must be"),
        ({}, _keyframe(time="0"), r"keyframes\[0\].time must be a number"),
        ({}, _keyframe(eye=[0, 5]), r"keyframes\[0\].eye must be"),
        ({}, _keyframe(target=[0, 0, "0"]), r"keyframes\[0\].target must be"),
        ({}, _keyframe(sun="noon"), r"keyframes\[0\].sun must be"),
        ({}, {"camera": {"keyframes": ["key"]}}, r"keyframes\[0\] must be a table"),
    ],
    ids=lambda v: repr(v)[:40],
)
def test_load_spec_refuses_wrong_types_up_front(tmp_path, render, top, match) -> None:
    with pytest.raises(SpecError, match=match):
        load_spec(_spec(tmp_path, render, **top), base_dir=tmp_path)


def test_load_spec_refuses_a_float_spp_in_toml(tmp_path) -> None:
    path = tmp_path / "spec.toml"
    path.write_text(
        '[output]\ndir = "out"\n\n[render]\nsize = [32, 32]\nspp = 32.0\n\n[[scenes]]\nprocedural = "wires"\n'
    )
    with pytest.raises(SpecError, match=r"spp must be an integer.*write spp=32") as info:
        load_spec(path)
    assert isinstance(info.value, IzbValueError)


def test_load_spec_converts_toml_arrays_to_tuples(tmp_path) -> None:
    settings = {"lut_resolution": [64, 64], "background": [0, 0, 1], "cascades": 2, "cascade_splits": [0.5]}
    spec = load_spec(_spec(tmp_path, {"spp": 8, "settings": settings}), base_dir=tmp_path)
    assert spec.settings.lut_resolution == (64, 64) and spec.settings.background == (0.0, 0.0, 1.0)
    assert spec.settings.cascade_splits == (0.5,)
    hash(spec.settings)


# -- Python 3.10: tomli stands in for tomllib --------------------------------------------------


def test_pyproject_declares_tomli_for_python_before_3_11() -> None:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert project["requires-python"] == ">=3.10"
    assert "tomli>=1.1; python_version < '3.11'" in project["dependencies"]


def test_spec_loader_falls_back_to_tomli_without_tomllib() -> None:
    code = (
        "import sys, types\n"
        f"sys.path.insert(0, {str(ROOT)!r})\n"
        "import tomllib as real\n"
        "fake = types.ModuleType('tomli')\n"
        "fake.loads, fake.TOMLDecodeError = real.loads, real.TOMLDecodeError\n"
        "sys.modules['tomli'] = fake\n"
        "sys.modules['tomllib'] = None  # as on Python 3.10: import tomllib fails\n"
        "from izbshadow.dataset import spec\n"
        "assert spec.tomllib is fake, spec.tomllib\n"
        "print('tomli')\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "tomli"


@pytest.mark.gl
@pytest.mark.parametrize("scale", [1e-12, 1e11])
def test_scenes_too_small_or_large_for_float32_are_refused(renderer, scale) -> None:
    """Outside the checked sizes the IZB lost shadows (diagonal 4e12) or pixels (4e-11)."""
    ps = scenes.get("ground_sphere", triangles=500)
    scene, camera = scaled(ps, scale)
    with pytest.raises(IzbValueError, match=r"diagonal of .* scale the scene's vertices"):
        renderer.render(scene, camera, ps.light)


@pytest.mark.gl
@pytest.mark.reference
@pytest.mark.parametrize("scale", [2.5e-9, 2.4e9])  # diagonals 1e-7 and 0.97e11
def test_scenes_at_the_edges_of_the_checked_sizes_match_embree(renderer, scale, report_rate) -> None:
    from izbshadow import reference

    renderer.resize(64, 48)
    ps = scenes.get("ground_sphere", triangles=4000)
    scene, camera = scaled(ps, scale)
    res = renderer.render(scene, camera, ps.light, izb.Settings(light_resolution=256))
    ref = reference.visibility(scene, res, ps.light)
    rate = reference.agreement(res.visibility, ref, res.valid)
    report_rate(
        f"ground_sphere x{scale:g}: {rate:.5f} of {int(res.valid.sum())} valid pixels agree with Embree"
    )
    assert res.valid.sum() > 500 and ((res.visibility == 0) & res.valid).sum() > 20
    assert rate >= 0.999
