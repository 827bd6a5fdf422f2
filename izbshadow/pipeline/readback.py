"""Read the frame's GPU outputs back into a RenderResult (row 0 = top of the image)."""

from __future__ import annotations

import time
from typing import Any

import moderngl
import numpy as np

from izbshadow.attribution import pixel_occluders
from izbshadow.errors import IzbOverflowError, IzbOverflowWarning, warn_caller
from izbshadow.pipeline.frame import Frame
from izbshadow.pipeline.layout import COUNTER_SLOTS, grid_images
from izbshadow.pipeline.list_statistics import list_statistics
from izbshadow.pipeline.passes.gbuffer import shade_writes_normals
from izbshadow.pipeline.passes.hot_spots import hot_spots_run
from izbshadow.pipeline.passes.prepass import prepass_runs
from izbshadow.result import COUNTER_NAMES, NOT_READ, RenderResult, popcount32
from izbshadow.settings import OPTIONAL_OUTPUTS


class Staging:
    """Reusable host buffers: textures are ``read_into`` them instead of into fresh ``bytes``
    (a fresh allocation of a whole image costs page faults on every read)."""

    def __init__(self) -> None:
        self._buffers: dict[tuple[str, ...], np.ndarray] = {}

    def _buffer(self, key: tuple[str, ...], shape: tuple[int, ...], dtype: type) -> np.ndarray:
        buf = self._buffers.get(key)
        if buf is None or buf.shape != shape:
            buf = self._buffers[key] = np.empty(shape, dtype)
        return buf

    def read(self, tex: moderngl.Texture, channels: int, dtype: type) -> np.ndarray:
        """(H, W, channels) view of a texture, row 0 = top (GL rows start at the bottom)."""
        key = ("tex", str(channels), np.dtype(dtype).str)
        buf = self._buffer(key, (tex.height, tex.width, channels), dtype)
        tex.read_into(buf)
        return buf[::-1]

    def read_rgb(self, fbo: moderngl.Framebuffer, attachment: int) -> np.ndarray:
        """(H, W, 3) float32 of one float attachment, row 0 = top, in a fresh contiguous array:
        the GL drops the fourth channel as it copies, so only the rows are flipped here (a
        strided copy of a 4-channel read costs 3x as long)."""
        width, height = fbo.size
        buf = self._buffer(("rgb", str(attachment)), (height, width, 3), np.float32)
        fbo.read_into(buf, components=3, attachment=attachment, dtype="f4")
        rows: np.ndarray = buf[::-1].copy()  # always a copy (ascontiguousarray keeps a one-row view)
        return rows

    def read_buffer(self, buffer: moderngl.Buffer, dtype: type, height: int, width: int) -> np.ndarray:
        """(H, W) view of a per-pixel storage buffer, row 0 = top."""
        buf = self._buffer(("ssbo", np.dtype(dtype).str), (height, width), dtype)
        buffer.read_into(buf)
        return buf[::-1]


def read_counters(buffer: moderngl.Buffer) -> dict[str, int]:
    """Decode the counters block into named integers."""
    raw = np.frombuffer(buffer.read(), dtype=np.uint32)
    return {name: int(raw[i]) for i, name in enumerate(COUNTER_SLOTS)}


def assemble_result(
    frame: Frame,
    counters: dict[str, int],
    timings: dict[str, float],
    clock: str,
    staging: Staging,
) -> RenderResult:
    h, w = frame.height, frame.width
    start = time.perf_counter()
    screen = frame.screen
    mask = staging.read(screen.mask, 2, np.uint32)
    flags = mask[..., 1]
    surface = (flags & 1) != 0
    valid = (flags & 2) != 0
    visibility = np.ascontiguousarray(mask[..., 0])
    settings = frame.settings
    outputs = OPTIONAL_OUTPUTS if settings.outputs is None else settings.outputs
    origin = frame.scene.origin
    local = position = normal = color = lit = object_id = shadow_free = NOT_READ
    occluder = occluder_distance = occluder_samples = NOT_READ
    if "object_id" in outputs:
        object_id = object_of(frame.scene.face_objects, (flags >> 2).astype(np.int64) - 1)
    if settings.occluders:
        occluder, occluder_distance, occluder_samples = read_occluders(frame, staging, visibility, valid)
    if "position" in outputs:
        # The G-buffer already holds NaN where no surface is.
        local = staging.read_rgb(screen.surface_attributes, 0)
        # World positions in float32 (what float32 can hold); position_local keeps the exact
        # values. Both are read-only, so without an origin they can share one array.
        position = local + origin.astype(np.float32) if origin.any() else local
    if "normal" in outputs:
        normal = staging.read_rgb(screen.surface_attributes, 1)
    if "color" in outputs:
        color = staging.read_rgb(screen.output, 0)
    if "shadow_free" in outputs:
        normal_written = shade_writes_normals(settings)
        shadow_free = staging.read_rgb(screen.output_for(normal_written, True), 3 if normal_written else 2)
    if "lit" in outputs:
        if settings.method == "shadow_map" and frame.lit_at_all:
            pcf = staging.read_buffer(screen.pcf_lit, np.float32, h, w)
            lit = np.where(valid, pcf, np.float32(1.0)).astype(np.float32)
        else:
            lit = (popcount32(visibility).astype(np.float32) / settings.spp).astype(np.float32)
    timings = dict(timings)
    timings["readback"] = (time.perf_counter() - start) * 1e3

    all_counters = {name: int(counters.get(name, 0)) for name in COUNTER_NAMES}
    # The raster counts its fragments with a query, the compute walk on the GPU.
    all_counters["light_fragments"] = int(counters.get("light_fragments", 0)) + frame.counts.light_fragments
    all_counters.update(
        {
            "valid_pixels": int(counters.get("valid_pixels", 0)),
            "coarse_footprints": int(counters.get("coarse_footprints", 0)),
            "light_triangles": int(counters.get("light_triangles", 0)) + frame.counts.light_triangles,
            "triangles": frame.scene.triangle_count,
            "dropped_degenerate": frame.scene.dropped_degenerate,
            "light_resolution": frame.light_resolution,
        }
    )
    if hot_spots_run(frame):
        all_counters["hot_spot_frusta"] = len(frame.hot_spots)
        all_counters["hot_spot_samples"] = int(counters.get("hot_spot_samples", 0))
    if prepass_runs(frame):
        for name in ("prepass_lit", "prepass_shadowed", "prepass_nodes_saved"):
            all_counters[name] = int(counters.get(name, 0))
    if not settings.counters:
        # Only what the host knows; GPU counting was switched off (overflow is always
        # counted: it says a mask may be wrong).
        for name in (*COUNTER_NAMES, "light_triangles"):
            if name != "overflow":
                all_counters[name] = 0
        all_counters["pixels"] = int(surface.sum())
        all_counters["valid_pixels"] = int(valid.sum())
    if all_counters["overflow"]:
        # Approximate insertion spreads its nodes within the eight slots, and exact insertion
        # counts before it inserts: a node left out is a bug the mask may show.
        message = (
            f"{all_counters['overflow']} IZB nodes did not fit their pixel's slots "
            "(counters['overflow']); their samples may miss occluders. Please report this bug "
            "with the scene and settings"
        )
        if settings.strict:
            raise IzbOverflowError(message)
        warn_caller(message, IzbOverflowWarning)
    statistics: dict[str, Any] = {}
    lengths = None
    if settings.statistics and settings.method == "izb":
        grids = frame.grids
        # The frame's frusta only: the grids may hold room for hot spots it did not place.
        lengths = grid_images(np.frombuffer(grids.list_length.read(), np.uint32), grids.resolution)
        lengths = lengths[: max(len(frame.frusta), 1)]
        statistics = list_statistics(lengths, all_counters["izb_nodes"], all_counters["valid_pixels"])
    frustum = next((f for f in frame.frusta if f is not None), None)
    for arr in (
        shadow_free,
        visibility,
        lit,
        valid,
        surface,
        position,
        local,
        normal,
        color,
        object_id,
        occluder,
        occluder_distance,
        occluder_samples,
    ):
        arr.setflags(write=False)
    return RenderResult(
        visibility=visibility,
        lit=lit,
        valid=valid,
        position=position,
        position_local=local,
        normal=normal,
        color=color,
        object_id=object_id,
        shadow_free=shadow_free,
        occluder=occluder,
        occluder_distance=occluder_distance,
        occluder_samples=occluder_samples,
        view=frame.view,
        proj=frame.proj,
        light_view=frustum.view if frustum is not None else np.eye(4),
        light_proj=frustum.proj if frustum is not None else np.eye(4),
        origin=np.array(origin, dtype=np.float64),
        counters=all_counters,
        timings_ms=timings,
        clock=clock,
        settings=settings,
        frusta=frame.frusta,
        statistics=statistics,
        extra=_result_extra(frame, lengths),
        surface=surface,
    )


def object_of(face_objects: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(H, W) int32 object of each pixel's face (``faces`` (H, W) int64, -1: none), -1 where none."""
    lookup = np.append(face_objects.astype(np.int32), np.int32(-1))  # index -1: no face
    objects: np.ndarray = lookup[np.where(faces >= 0, faces, -1)]
    return objects


def read_occluders(
    frame: Frame, staging: Staging, visibility: np.ndarray, valid: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``occluder``, ``occluder_distance`` and ``occluder_samples`` (each (H, W)) from the
    attribution walks' per-sample blockers (Settings.occluders; :mod:`izbshadow.attribution`):
    -1, NaN and 0 where no valid sample is shadowed."""
    h, w, spp = frame.height, frame.width, frame.settings.spp
    raw = np.frombuffer(frame.screen.blockers_for(spp).read(), np.uint32, count=h * w * spp * 2)
    pairs = raw.reshape(h, w, spp, 2)[::-1]  # GL rows start at the bottom
    triangle = pairs[..., 1].astype(np.int64)
    blocked = (triangle != 0xFFFFFFFF) & valid[..., None]
    objects = np.where(blocked, object_of(frame.scene.face_objects, np.where(blocked, triangle, -1)), -1)
    distances = pairs[..., 0].view(np.float32)
    return pixel_occluders(objects, distances)


def _result_extra(frame: Frame, lengths: np.ndarray | None) -> dict[str, Any]:
    """``RenderResult.extra``: the camera, the frusta's plan, and what the frame found."""
    counts = frame.counts
    found = {
        "frustum_turns_deg": counts.frustum_turns_deg,
        "light_walk_tiles": counts.light_walk_tiles,
        "frustum_culling": counts.frustum_culling,
        "list_lengths": lengths,
    }
    extra: dict[str, Any] = {"camera": frame.camera, "plan": frame.frustum_plan}
    extra.update({name: value for name, value in found.items() if value is not None})
    return extra
