"""What the light raster and the compute walk share: the list walk's switches, one frustum's
footprint uniforms, and the buffers a walk reads and writes (glsl/common/list_walk.glsl,
common/light_footprint.glsl, common/visibility_test.glsl)."""

from __future__ import annotations

from typing import Any

import numpy as np

from izbshadow.gl.dispatch import Program, set_uniforms
from izbshadow.lights import is_positional
from izbshadow.pipeline.frame import Frame
from izbshadow.pipeline.layout import TEST_RECORD_BYTES, TEST_RECORD_HEADER_BYTES, Binding
from izbshadow.pipeline.passes.edge_masks import EdgeMaskTables

# A box no plane has in front of it (common/light_footprint.glsl's samples_in_front).
_NO_BOX = (np.full(3, -1e30), np.full(3, 1e30))


def sloped_zcull(frame: Frame) -> bool:
    """Whether the z-cull compares each texel with the occluder's own sloped depth
    (``Settings.sloped_zcull``): 1 spp, directional lights, with the z-cull on. Elsewhere it
    compares the occluder's nearest depth."""
    settings = frame.settings
    directional = not is_positional(frame.light)
    return settings.sloped_zcull and settings.zcull and settings.spp == 1 and directional


def alpha_test(frame: Frame) -> int:
    """ALPHA_TEST (glsl/common/alpha_test.glsl): 1 when the scene has alpha-tested materials."""
    return int(frame.scene.alpha_tested)


def bind_surface(program: Program, frame: Frame) -> None:
    """Bind the scene's surface records and textures, where the alpha test needs them."""
    surface = frame.scene_buffers.surface
    if surface is not None:
        surface.bind(program)


def walk_defines(frame: Frame) -> dict[str, int]:
    """The list walk's switches."""
    settings = frame.settings
    assert settings.pipelining is not None  # the plan resolves it (Settings.for_image)
    defines = {
        **frame.light_defines,
        # Attribution tests every blocker of a pixel: no node may be dropped.
        "NODE_REMOVAL": int(settings.node_removal and not settings.occluders),
        "SKIP_UNCHANGED": int(settings.skip_unchanged_masks),
        "PIPELINED": int(settings.pipelining),
        "PLANE_CULLING": int(settings.plane_culling),
        "SLOPED_ZCULL": int(sloped_zcull(frame)),
        # The second attribution walk repeats the first's work: count it once.
        "COUNTERS": int(settings.counters and frame.attribution_stage != 2),
        "SPP": settings.spp,
        "RECORD_TESTS": int(frame.record is not None),
        "LOOP_CANARY": int(frame.loop_canary),
        "ALPHA_TEST": alpha_test(frame),
        "ATTRIBUTION": frame.attribution_stage,
        "NODE_POOL": int(frame.node_pool is not None),
    }
    if settings.spp > 1:
        defines["MASK_TEST_EXACT"] = int(settings.mask_test == "exact")
    return defines


def frustum_walk_uniforms(frame: Frame) -> dict[str, Any]:
    """The uniforms of the footprints over the frustum at ``frame.frustum_index``."""
    fitted = frame.fitted_frustum
    return {
        **frame.uniforms,
        "u_dilation": frame.settings.effective_dilation,
        "u_light_matrix": fitted.matrix,
        "u_clip_w": fitted.clip_w,
        "u_grid_offset": frame.grids.grid_offset(frame.frustum_index),
        **sample_box_uniforms(fitted.sample_box, frame.uniforms["u_eye_local"], frame.settings.spp),
    }


def sample_box_uniforms(box: np.ndarray | None, eye_local: object, spp: int) -> dict[str, Any]:
    """The plane cull's uniforms (common/light_footprint.glsl's samples_in_front): the
    frustum's (2, 3) box of tested points, scene-local, and per axis the largest |coordinate|
    its visibility tests evaluate a plane at: the box's, and at 8-32 spp also the camera's
    (those tests start from its position)."""
    lo, hi = _NO_BOX if box is None else (np.asarray(box[0]), np.asarray(box[1]))
    extent = np.maximum(np.abs(lo), np.abs(hi))
    if spp > 1:
        extent = np.maximum(extent, np.abs(np.asarray(eye_local, np.float64)))
    return {"u_sample_box_lo": tuple(lo), "u_sample_box_hi": tuple(hi), "u_sample_extent": tuple(extent)}


def bind_walk_inputs(program: Program, frame: Frame, edge_masks: EdgeMaskTables) -> None:
    """Bind what a list walk reads and writes, the test records while the speed of light
    records, and the multi-sample inputs."""
    frame.screen.samples.bind_to_storage_buffer(Binding.SAMPLES)
    frame.grids.heads.bind_to_storage_buffer(Binding.HEADS)
    if frame.node_pool is not None:
        frame.node_pool[0].bind_to_storage_buffer(Binding.NEXT_NODES)
        frame.node_pool[1].bind_to_storage_buffer(Binding.NODE_PIXELS)
    else:
        frame.screen.next_nodes.bind_to_storage_buffer(Binding.NEXT_NODES)
    frame.screen.occluded.bind_to_storage_buffer(Binding.OCCLUDED)
    frame.fixed.counters.bind_to_storage_buffer(Binding.COUNTERS)
    if frame.record is not None:
        frame.record.bind_to_storage_buffer(Binding.TEST_RECORDS)
        capacity = (frame.record.size - TEST_RECORD_HEADER_BYTES) // TEST_RECORD_BYTES
        set_uniforms(program, {"u_record_capacity": capacity})
    bind_multisample(program, frame, edge_masks)
    if alpha_test(frame):
        bind_surface(program, frame)
    if frame.attribution_stage:
        frame.screen.blockers_for(frame.settings.spp).bind_to_storage_buffer(Binding.BLOCKERS)


def bind_multisample(program: Program, frame: Frame, edge_masks: EdgeMaskTables) -> None:
    """At 8-32 spp: the footprint frames, the edge-mask table and the sample offsets."""
    if frame.settings.spp == 1:
        return
    frame.screen.frames.bind_to_storage_buffer(Binding.FRAMES)
    edge_masks.bind(program, frame.settings)
