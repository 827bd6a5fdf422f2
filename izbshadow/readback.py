"""Read the frame's GPU outputs back into a RenderResult (row 0 = top of the image)."""

from __future__ import annotations

import time

import numpy as np

from .camera import Camera
from .frame import Frame
from .result import COUNTER_NAMES, RenderResult


def _texture(tex, channels: int, dtype: type, height: int, width: int) -> np.ndarray:
    data = np.frombuffer(tex.read(), dtype=dtype).reshape(height, width, channels)
    return data[::-1]  # GL rows start at the bottom


def popcount32(values: np.ndarray) -> np.ndarray:
    """Set bits per uint32 element."""
    v = np.asarray(values, np.uint32)
    if hasattr(np, "bitwise_count"):
        return np.bitwise_count(v).astype(np.uint32)
    v = v - ((v >> 1) & 0x55555555)
    v = (v & 0x33333333) + ((v >> 2) & 0x33333333)
    return (((v + (v >> 4)) & 0x0F0F0F0F) * 0x01010101 & 0xFFFFFFFF) >> 24


def assemble_result(
    frame: Frame, camera: Camera, counters: dict[str, int], timings: dict[str, float], clock: str
) -> RenderResult:
    h, w = frame.height, frame.width
    start = time.perf_counter()
    screen = frame.screen
    mask = _texture(screen.mask, 2, np.uint32, h, w)
    surface = (mask[..., 1] & 1) != 0
    valid = (mask[..., 1] & 2) != 0
    visibility = np.ascontiguousarray(mask[..., 0])
    local = _texture(screen.position, 4, np.float32, h, w)[..., :3]
    local = np.where(surface[..., None], local, np.float32(np.nan)).astype(np.float32)
    origin = frame.scene.scene.origin
    position = (local.astype(np.float64) + origin).astype(np.float32)
    normal = _texture(screen.normal, 4, np.float32, h, w)[..., :3]
    normal = np.where(surface[..., None], normal, np.float32(np.nan)).astype(np.float32)
    color = np.ascontiguousarray(_texture(screen.color, 4, np.float32, h, w)[..., :3])
    settings = frame.settings
    if settings.method == "shadow_map" and frame.frustum is not None:
        pcf = np.frombuffer(screen.pcf_lit.read(), np.float32).reshape(h, w)[::-1]
        lit = np.where(valid, pcf, 1.0).astype(np.float32)
    else:
        lit = (popcount32(visibility).astype(np.float32) / settings.spp).astype(np.float32)
    timings = dict(timings)
    timings["readback"] = (time.perf_counter() - start) * 1e3

    all_counters = {name: int(counters.get(name, 0)) for name in COUNTER_NAMES}
    all_counters.update(
        {
            "valid_pixels": int(counters.get("valid_pixels", 0)),
            "triangles": frame.scene.triangle_count,
            "dropped_degenerate": frame.scene.scene.dropped_degenerate,
            "light_resolution": frame.light_resolution,
        }
    )
    if not settings.counters:
        # Only what the host knows; GPU counting was switched off.
        for name in COUNTER_NAMES:
            all_counters[name] = 0
        all_counters["pixels"] = int(surface.sum())
        all_counters["valid_pixels"] = int(valid.sum())
    frustum = frame.frustum
    for arr in (visibility, lit, valid, position, local, normal, color):
        arr.setflags(write=False)
    return RenderResult(
        visibility=visibility,
        lit=lit,
        valid=valid,
        position=position,
        position_local=local,
        normal=normal,
        color=color,
        view=frame.extra["view"],
        proj=frame.extra["proj"],
        light_view=frustum.view if frustum is not None else np.eye(4),
        light_proj=frustum.proj if frustum is not None else np.eye(4),
        origin=np.array(origin, dtype=np.float64),
        counters=all_counters,
        timings_ms=timings,
        clock=clock,
        settings=settings,
        extra={"frustum": frustum, "camera": camera},
    )
