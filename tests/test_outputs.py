"""Settings.outputs: a render reads back only the images named, the rest are absent with an
error that names what to add, and what is read is what a full read gives, bit for bit."""

from __future__ import annotations

import copy
import dataclasses
import pickle

import numpy as np
import pytest

import izbshadow as izb
from izbshadow import scenes
from izbshadow.errors import OutputNotReadError
from izbshadow.pipeline.plan import storage_blocks

pytestmark = [pytest.mark.gl]

W, H = 96, 64


def _frame(renderer, **settings):
    renderer.resize(W, H)
    ps = scenes.get("ground_sphere", triangles=4000)
    return renderer.render(ps.scene, ps.camera, ps.light, izb.Settings(light_resolution=256, **settings))


def test_a_render_without_outputs_holds_the_masks_only(renderer) -> None:
    full = _frame(renderer)
    masks = _frame(renderer, outputs=())
    assert masks.outputs == ("visibility", "valid")
    for name in ("visibility", "valid", "surface"):
        assert np.array_equal(getattr(masks, name), getattr(full, name)), name
    for name, output in [
        ("lit", "lit"),
        ("position_local", "position"),
        ("normal", "normal"),
        ("color", "color"),
    ]:
        assert not hasattr(masks, name)
        with pytest.raises(OutputNotReadError, match=f"add '{output}' to Settings.outputs"):
            getattr(masks, name)
    assert "shade" in masks.timings_ms  # the masks are written by the shade pass, without colour
    assert masks.counters["pixels"] == full.counters["pixels"] == int(full.surface.sum())
    assert "outputs=(visibility, valid)" in repr(masks)


def test_each_output_read_is_the_full_reads_bit_for_bit(renderer) -> None:
    full = _frame(renderer)
    screen = renderer.pipeline.targets.screen
    with renderer.ctx:
        raw = np.frombuffer(screen.position.read(), np.float32).reshape(H, W, 4)[::-1, :, :3]
    assert np.array_equal(full.position_local, raw, equal_nan=True)
    assert np.isnan(full.position[~full.surface]).all() and np.isfinite(full.position[full.surface]).all()
    assert np.array_equal(full.surface, ~np.isnan(full.position[..., 0]))
    for outputs in [("position",), ("normal", "lit"), ("color",)]:
        part = _frame(renderer, outputs=outputs)
        names = [n for n in ("lit", "position", "position_local", "normal", "color") if hasattr(part, n)]
        assert set(names) == {*outputs, *(["position_local"] if "position" in outputs else [])}
        for name in names:
            assert np.array_equal(getattr(part, name), getattr(full, name), equal_nan=True), name
            assert getattr(part, name).flags.c_contiguous and not getattr(part, name).flags.writeable
        assert np.array_equal(part.visibility, full.visibility)


def test_the_normal_image_is_drawn_only_when_read(renderer) -> None:
    """Pass 1 writes positions and faces only; the normal image (drawn from them) is drawn
    only for a render that reads normals back."""
    full = _frame(renderer)
    screen = renderer.pipeline.targets.screen
    with renderer.ctx:
        screen.normals.clear(7.0, 7.0, 7.0, 7.0)
    _frame(renderer, outputs=("lit", "position", "color"))
    with renderer.ctx:
        untouched = np.frombuffer(screen.normal.read(), np.float32)
    assert (untouched == 7.0).all()
    again = _frame(renderer, outputs=("normal",))
    assert np.array_equal(again.normal, full.normal, equal_nan=True)


def test_outputs_name_fields_and_refuse_unknown_ones() -> None:
    assert izb.Settings(outputs=["color", "visibility", "position_local"]).outputs == ("position", "color")
    for bad in ["color", ("colour",), 3]:
        with pytest.raises(izb.IzbValueError, match="outputs"):
            izb.Settings(outputs=bad)


def test_a_result_without_some_outputs_pickles_and_copies(renderer) -> None:
    masks = _frame(renderer, outputs=("lit",))
    again = pickle.loads(pickle.dumps(masks))
    assert again.outputs == masks.outputs == ("visibility", "valid", "lit")
    assert np.array_equal(again.lit, masks.lit)
    copied = copy.copy(masks)
    assert copied.outputs == masks.outputs and not hasattr(copied, "color")


def test_bands_stitch_only_what_was_read(renderer, monkeypatch) -> None:
    renderer.resize(W, H)
    ps = scenes.get("ground_sphere", triangles=4000)
    settings = izb.Settings(light_resolution=64, cascades=1, outputs=("normal",))
    whole = renderer.render(ps.scene, ps.camera, ps.light, settings)
    resolved = settings.for_image(W, H, renderer.pipeline.device_class)
    per_pixel = max(size for _, size, _ in storage_blocks(W, H, resolved, ps.light)[:2])
    pipeline = renderer.pipeline
    monkeypatch.setattr(
        pipeline, "limits", dataclasses.replace(pipeline.limits, max_block_bytes=per_pixel // 3 + 1)
    )
    banded = renderer.render(ps.scene, ps.camera, ps.light, settings)
    assert len(banded.extra["bands"]) > 1
    assert banded.outputs == ("visibility", "valid", "normal")
    assert np.array_equal(banded.visibility, whole.visibility)
    assert np.array_equal(banded.normal, whole.normal, equal_nan=True)
    assert np.array_equal(banded.surface, whole.surface)


def test_a_one_row_image_is_a_copy_the_next_render_leaves_alone(renderer) -> None:
    """Read-back images are the result's own arrays, even one row high (where a flipped view
    is already contiguous and numpy would not copy it)."""
    renderer.resize(16, 1)
    ps = scenes.get("ground_sphere", triangles=2000)
    first = renderer.render(ps.scene, ps.camera, ps.light, izb.Settings(light_resolution=64))
    kept = {name: np.array(getattr(first, name)) for name in ("position_local", "normal", "color")}
    renderer.resize(16, 1)
    other = scenes.get("wires", triangles=2000)  # other positions, normals and colours
    renderer.render(other.scene, other.camera, other.light, izb.Settings(light_resolution=64))
    for name, before in kept.items():
        assert np.shares_memory(getattr(first, name), before) is False
        assert np.array_equal(getattr(first, name), before, equal_nan=True), name
    renderer.resize(W, H)
