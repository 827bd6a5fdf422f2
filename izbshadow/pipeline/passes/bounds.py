"""Pass 2: scene bounds -> light frusta (paper 5.2, 6.4)."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import moderngl
import numpy as np

from izbshadow.gl.dispatch import dispatch_2d, groups_for, set_uniforms
from izbshadow.gl.shaders import ShaderLibrary
from izbshadow.lights import DirectionalLight, PointLight
from izbshadow.pipeline.frame import Frame
from izbshadow.pipeline.layout import MAX_FRUSTA, MAX_HOT_SPOTS, SLOT_BOX, SLOT_UINTS, SLOT_VALUES, Binding
from izbshadow.pipeline.light_fit import (
    FrustumPlan,
    clamp_to_scene,
    fit_light_frustum,
    plan_frusta,
    rotated_extents,
    turned_view,
    widen_sparse_extents,
)
from izbshadow.pipeline.passes.gbuffer import use_gbuffer
from izbshadow.result import LightFrustum

# Where each direction of light_fit.FIT_ANGLES sits among a slot's 12 values: x, y, then the
# six turned ones (values 2 and 3 are depth and an unused one).
_DIRECTION_VALUES = [0, 4, 5, 6, 1, 7, 8, 9]
# Mode 0 for cascades (where to split them) reads every 4th pixel of every 4th row: splits
# need only the rough depth range (a point light's single frustum is aimed from all pixels).
SPLIT_STRIDE = 4
#: Pixels a side that one bounds.comp invocation reduces in registers before its atomics
#: (fewer atomics; a GPU still gets hundreds of groups at 1080p).
PIXELS_PER_SIDE = 8
_EMPTY_SLOT = np.array([0xFFFFFFFF] * SLOT_VALUES + [0] * SLOT_VALUES + [0, 0, 0, 0], dtype=np.uint32)


def ordered_to_float(keys: np.ndarray) -> np.ndarray:
    """Inverse of GLSL ``float_to_ordered`` (glsl/common/encode.glsl)."""
    keys = np.asarray(keys, dtype=np.uint32)
    negative = (keys & np.uint32(0x80000000)) == 0
    bits = np.where(negative, ~keys, keys & np.uint32(0x7FFFFFFF)).astype(np.uint32)
    return bits.view(np.float32).astype(np.float64)


def frustum_uniforms(
    plan: FrustumPlan | None,
    matrices: list[np.ndarray | None] | None = None,
    hot_spots: list[tuple[int, np.ndarray]] | None = None,
) -> dict[str, Any]:
    """The uniforms of glsl/common/frusta.glsl for a plan (and, once fitted, its matrices,
    None where a frustum holds no sample, followed by those of ``hot_spots``: (parent
    frustum, NDC (lo.x, lo.y, hi.x, hi.y)) each)."""
    views = np.repeat(np.eye(4)[None], MAX_FRUSTA, axis=0)
    splits = np.full(MAX_FRUSTA + 1, 3.0e38)
    splits[0] = -3.0e38
    count = 1
    if plan is not None:
        count = plan.count
        views[:count] = plan.views
        finite = np.clip(plan.splits, -3.0e38, 3.0e38)
        splits[: len(finite)] = finite
    mats = np.repeat(np.eye(4)[None], MAX_FRUSTA, axis=0)
    fitted = (1 << MAX_FRUSTA) - 1
    if matrices is not None:
        for i, m in enumerate(matrices):
            if m is None:
                fitted &= ~(1 << i)
            else:
                mats[i] = m
    hot = hot_spots or []
    parents = np.zeros(MAX_HOT_SPOTS, np.int32)
    rects = np.zeros((MAX_HOT_SPOTS, 4))
    for h, (parent, rect) in enumerate(hot):
        parents[h], rects[h] = parent, rect
    return {
        "u_light_views": views,
        "u_light_matrices": mats,
        "u_cascade_splits": splits,
        "u_frustum_count": count + len(hot),
        "u_base_frusta": count,
        "u_fitted_frusta": fitted,
        "u_hot_count": len(hot),
        "u_hot_parents": parents,
        "u_hot_rects": rects,
    }


class BoundsPass:
    """Reduce the valid samples on the GPU, plan the light frusta and fit each to its samples.

    Reads: the G-buffer (positions, faces and their normals). Writes: ``frame.frustum_plan``
    and ``frame.frusta`` (one fitted frustum per planned one, ``None`` where it holds no
    sample; empty when no pixel faces the light).
    """

    name = "bounds"

    def __init__(self, ctx: moderngl.Context, shaders: ShaderLibrary) -> None:
        self.ctx = ctx
        self.shaders = shaders

    def _reduce(
        self, frame: Frame, mode: int, plan: FrustumPlan | None, stride: int = 1, rotated: bool = False
    ) -> list[tuple[np.ndarray, np.ndarray, int, int]]:
        """Per slot: (min (12,), max (12,), count, behind), over every ``stride``-th pixel; with
        ``rotated``, values 4-9 are the extents along six turned directions."""
        shader = self.shaders.compute(
            "bounds.comp",
            {
                "BOUNDS_MODE": mode,
                "SPP": frame.settings.spp,
                "FRUSTA": plan.count if plan is not None else 1,
                "STRIDE": stride,
                "ROTATED_FIT": int(rotated),
                "PIXELS_PER_SIDE": PIXELS_PER_SIDE,
                **frame.light_defines,
            },
            label="izb.bounds",
        )
        set_uniforms(shader, {**frame.uniforms, **frustum_uniforms(plan)})
        fixed = frame.fixed
        fixed.bounds.write(np.tile(_EMPTY_SLOT, MAX_FRUSTA).tobytes())
        fixed.bounds.bind_to_storage_buffer(Binding.BOUNDS)
        use_gbuffer(frame)
        # 8x8 invocations of PIXELS_PER_SIDE-square pixel blocks, times the stride
        # (glsl/bounds.comp).
        side = 8 * PIXELS_PER_SIDE * stride
        dispatch_2d(shader, groups_for(frame.width, side), groups_for(frame.height, side))
        self.ctx.memory_barrier(moderngl.ALL_BARRIER_BITS)
        raw = np.frombuffer(fixed.bounds.read(), dtype=np.uint32).reshape(MAX_FRUSTA, SLOT_UINTS)
        v = SLOT_VALUES
        return [
            (ordered_to_float(s[0:v]), ordered_to_float(s[v : 2 * v]), int(s[2 * v]), int(s[2 * v + 1]))
            for s in raw
        ]

    def execute(self, frame: Frame) -> None:
        scene = frame.scene
        origin = scene.origin
        settings = frame.settings
        light = frame.light
        cube = frame.plan.cube
        cascades = settings.resolved_cascades if settings.method == "izb" else 1
        depth_range, center = (1.0, 1.0), None
        if not cube and (cascades > 1 or isinstance(light, PointLight)):
            # A point light's single frustum is aimed at the samples' centre: aim it from all.
            stride = 1 if isinstance(light, PointLight) else SPLIT_STRIDE
            lo, hi, count, _ = self._reduce(frame, 0, None, stride)[0]
            if count == 0 and stride > 1:
                # The sparse grid can miss a small lit region: only every pixel says none.
                lo, hi, count, _ = self._reduce(frame, 0, None)[0]
            if count == 0:
                frame.frustum_plan, frame.frusta = None, ()
                return
            depth_range, center = (lo[3], hi[3]), 0.5 * (lo[:3] + hi[:3])
        fractions = settings.cascade_splits if cascades == settings.cascades else None
        plan = plan_frusta(light, origin, cascades, depth_range, center, cube, fractions)
        # Cascades are slices of the view frustum, often diagonal in the light's image plane:
        # each gets its grid turned to its samples' smallest bounding rectangle. Only at 1 spp:
        # 8-32 spp footprints span several texels, so finer texels add nodes without
        # shortening the longest lists.
        rotated = settings.rotate_cascades and settings.spp == 1 and not cube and plan.count > 1
        slots = self._reduce(frame, 1, plan, rotated=rotated)[: plan.count]
        frame.frustum_plan = plan
        if not any(s[2] for s in slots):
            frame.frusta = ()
            return
        # The frustum is padded by a texel of the grid it is drawn into: the baseline's depth map.
        izb = settings.method == "izb"
        texels = frame.light_resolution if izb else settings.effective_shadow_map_resolution
        fitted: list[LightFrustum | None] = []
        turns: list[float] = []
        for f, (lo, hi, count, behind) in enumerate(slots):
            view, sample_min, sample_max, angle = plan.views[f], lo[:3], hi[:3], 0.0
            if rotated and count:
                angle, rect_lo, rect_hi = rotated_extents(lo[_DIRECTION_VALUES], hi[_DIRECTION_VALUES])
                view = turned_view(view, angle)
                sample_min, sample_max = np.append(rect_lo, lo[2]), np.append(rect_hi, hi[2])
            turns.append(float(np.degrees(angle)))
            if settings.spp > 1 and count:
                sample_min, sample_max = clamp_to_scene(
                    light, view, sample_min, sample_max, scene.bounds - origin
                )
            if not count:
                fitted.append(None)
                continue
            if izb and settings.spp > 1 and settings.texels_per_pixel is not None:
                # Grids over few samples get coarser texels: footprints about a texel wide.
                positional = not isinstance(light, DirectionalLight)
                sample_min, sample_max = widen_sparse_extents(
                    sample_min, sample_max, count, texels, settings.texels_per_pixel, positional
                )
            fit = fit_light_frustum(
                light,
                view,
                sample_min,
                sample_max,
                behind,
                scene.bounds - origin,
                texels,
                check_width=not cube,
            )
            fitted.append(replace(fit, sample_box=np.stack([lo[SLOT_BOX], hi[SLOT_BOX]])))
        frame.frusta = tuple(fitted)
        if rotated:
            frame.counts.frustum_turns_deg = turns

    @property
    def nbytes(self) -> int:
        return 0

    def release(self) -> None:
        """Nothing of its own."""
