"""Keyframed animation and the temporal-stability measure: IZB holds still where ground truth
does; a shadow map crawls."""

from __future__ import annotations

import numpy as np
import pytest

import izbshadow as izb
from izbshadow import reference, scenes
from izbshadow.animation import Keyframe, frame_times, interpolate, temporal_instability
from izbshadow.result import popcount32


def _keys():
    cam0 = izb.Camera.look_at((0, 5, 10), (0, 0, 0))
    cam1 = izb.Camera.look_at((10, 5, 0), (0, 0, 0), fov_y=60)
    return [
        Keyframe(0.0, cam0, izb.DirectionalLight((0, -1, 0.5))),
        Keyframe(2.0, cam1, izb.DirectionalLight((0.5, -1, 0))),
    ]


def test_interpolate_blends_the_camera_and_light() -> None:
    cam, light = interpolate(_keys(), 1.0)
    assert np.allclose(cam.eye, (5, 5, 5)) and cam.fov_y == pytest.approx(52.5)
    assert np.allclose(light.direction, np.array([0.25, -1, 0.25]) / np.linalg.norm([0.25, -1, 0.25]))


def test_interpolate_clamps_to_the_first_and_last_keys() -> None:
    keys = _keys()
    assert interpolate(keys, -1.0)[0] is keys[0].camera and interpolate(keys, 9.0)[0] is keys[1].camera


def test_frame_times_span_the_keys_evenly() -> None:
    assert np.allclose(frame_times(_keys(), 5), [0, 0.5, 1, 1.5, 2])


def test_interpolate_refuses_mixed_light_types() -> None:
    keys = _keys()
    mixed = [keys[0], Keyframe(1.0, keys[1].camera, izb.PointLight((0, 5, 0)))]
    with pytest.raises(ValueError, match="light types"):
        interpolate(mixed, 0.5)


STEADY_TRUTH = [np.zeros((4, 4)), np.zeros((4, 4)), np.zeros((4, 4))]
ALL_VALID = [np.ones((4, 4), bool)] * 3


def test_temporal_instability_of_a_steady_sequence_is_zero() -> None:
    steady = temporal_instability(STEADY_TRUTH, STEADY_TRUTH, ALL_VALID)
    assert steady["mean"] == 0.0


def test_temporal_instability_counts_flicker_where_truth_is_steady() -> None:
    flicker = [np.zeros((4, 4)), np.ones((4, 4)), np.zeros((4, 4))]
    assert temporal_instability(flicker, STEADY_TRUTH, ALL_VALID)["mean"] == 1.0


def test_temporal_instability_needs_two_frames() -> None:
    with pytest.raises(ValueError, match="two or more"):
        temporal_instability(STEADY_TRUTH[:1], STEADY_TRUTH[:1], ALL_VALID[:1])


@pytest.mark.gl
@pytest.mark.reference
def test_izb_is_stable_where_a_shadow_map_crawls(renderer, report_rate) -> None:
    """The sun moves a little over 6 frames of the wires scene: where the ground truth's lit
    fraction holds still, IZB's does too (1 spp exactly; 32 spp within the edge-mask table's
    1-2 samples), while a shadow map's re-fitted grid crawls."""
    renderer.resize(96, 72)
    ps = scenes.get("wires", triangles=8000)
    base = np.asarray(ps.light.direction)
    keys = [
        Keyframe(0.0, ps.camera, izb.DirectionalLight(base)),
        Keyframe(1.0, ps.camera, izb.DirectionalLight(base + np.array([0.1, 0.0, 0.06]))),
    ]
    frames = 6
    embree = reference.EmbreeScene(ps.scene)
    lights = [interpolate(keys, float(t))[1] for t in frame_times(keys, frames)]
    runs = {
        "IZB 1 spp": (izb.Settings(light_resolution=256), 1 / 64),
        "IZB 32 spp": (izb.Settings(spp=32, light_resolution=256), 2 / 32 + 1e-6),
        "shadow map": (izb.Settings(method="shadow_map", light_resolution=256), 1 / 64),
    }
    rates = {}
    for name, (settings, threshold) in runs.items():
        results = list(renderer.render_sequence(ps.scene, keys, frames, settings))
        truth = [
            popcount32(reference.visibility(ps.scene, res, light, embree=embree)) / res.settings.spp
            for res, light in zip(results, lights, strict=True)
        ]
        rates[name] = temporal_instability(
            [r.lit for r in results], truth, [r.valid for r in results], threshold=threshold
        )["mean"]
    report_rate(
        "flicker where the truth holds still: " + ", ".join(f"{k} {v * 100:.3f} %" for k, v in rates.items())
    )
    assert rates["IZB 1 spp"] < 1e-4
    assert rates["IZB 32 spp"] < 0.002
    assert rates["shadow map"] > 0.005 and rates["shadow map"] > 10 * rates["IZB 32 spp"]
