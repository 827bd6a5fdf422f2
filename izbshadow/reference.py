"""Ground-truth hard shadows: Embree shadow rays per sample (``pip install embreex``).

The GPU renderer and this reference start their shadow rays from the same points
(:func:`ray_origins`) towards the same light (:func:`shadow_rays`), so a correct IZB
render agrees with :func:`visibility` bit for bit away from float32 ties.

Embree facts relied on (embreex 4.x ``EmbreeScene.run``): inputs must be float32;
``query="OCCLUDED"`` returns int32, ``-1`` where the ray is unoccluded and ``0``
(a geometry id) where it hits; ``dists`` is each ray's tfar (float, or a float32 array,
left unchanged); tnear is fixed at 0; both interval ends count as hits, so tfar is
lowered by one float32 ulp here to make the upper end open as the contract says.
Embree's hit distance itself is rounded (embreex 4.4.0.post1 puts a triangle at exactly
0.25 at 0.25 - 1 ulp), so a triangle within an ulp or two of tfar may go either way;
positional lights keep far clear of that with ``TFAR_SHRINK``.
The BVH is built lazily by the first ``run`` call.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from izbshadow.errors import IzbValueError
from izbshadow.lights import DirectionalLight, Light, PointLight, SpotLight
from izbshadow.result import popcount32
from izbshadow.scene import Scene

DEFAULT_CHUNK = 1 << 20
#: Relative part of the ray bias, times the largest |coordinate| of the point.
RELATIVE_BIAS = 1e-6
#: Positional lights: tfar = distance * (1 - TFAR_SHRINK), so the light's own
#: position (or a triangle at or beyond it) never shadows.
TFAR_SHRINK = 1e-6

_INSTALL_HINT = (
    'the Embree reference needs embreex: pip install "izbshadow[reference]" (or pip install embreex)'
)


class EmbreeScene:
    """Embree BVH over a Scene's local triangles; owns the embreex scene.

    ``build_seconds`` is the time to hand the triangles over and commit the BVH.
    ``chunk_size`` rays go to Embree per call, which bounds the float32 copies.
    """

    build_seconds: float

    def __init__(self, scene: Scene, *, chunk_size: int = DEFAULT_CHUNK) -> None:
        try:
            from embreex import mesh_construction, rtcore_scene
        except ImportError as exc:
            raise ImportError(_INSTALL_HINT) from exc
        if int(chunk_size) < 1:
            raise IzbValueError(f"chunk_size must be >= 1 ray, got {chunk_size}")
        self.chunk_size = int(chunk_size)
        self.origin = np.asarray(scene.origin, np.float64)
        self.triangle_count = scene.triangle_count
        start = time.perf_counter()
        self._scene: Any = rtcore_scene.EmbreeScene(robust=True)
        if self.triangle_count:
            tris = np.ascontiguousarray(scene.triangles_local(), dtype=np.float32)
            self._mesh: Any = mesh_construction.TriangleMesh(self._scene, tris)
            # run() commits the BVH on first use; do it now so build_seconds covers it.
            self._scene.run(
                np.zeros((1, 3), np.float32), np.array([[0, 0, 1]], np.float32), dists=0.0, query="OCCLUDED"
            )
        self.build_seconds = time.perf_counter() - start

    def occluded(self, origins: np.ndarray, directions: np.ndarray, tfar: np.ndarray | float) -> np.ndarray:
        """(K,) bool: True where a triangle lies at t in [0, tfar) along the ray.

        ``origins``, ``directions``: (K, 3), scene-local; ``tfar``: scalar or (K,).
        Rays with a non-finite origin or direction, or tfar <= 0, count as unoccluded.
        """
        org = np.asarray(origins, np.float64).reshape(-1, 3)
        dirs = np.asarray(directions, np.float64).reshape(-1, 3)
        k = len(org)
        if dirs.shape != (k, 3):
            raise IzbValueError(f"directions must have shape ({k}, 3), got {dirs.shape}")
        far = np.broadcast_to(np.asarray(tfar, np.float64), (k,))
        out = np.zeros(k, dtype=bool)
        ok = np.isfinite(org).all(1) & np.isfinite(dirs).all(1) & (far > 0)
        if not self.triangle_count or not ok.any():
            return out
        idx = np.flatnonzero(ok)
        for lo in range(0, len(idx), self.chunk_size):
            sel = idx[lo : lo + self.chunk_size]
            o32 = np.ascontiguousarray(org[sel], dtype=np.float32)
            d32 = np.ascontiguousarray(dirs[sel], dtype=np.float32)
            f32 = far[sel].astype(np.float32)
            f32 = np.nextafter(f32, np.float32(0))  # Embree's [tnear, tfar] -> [0, tfar)
            hit = self._scene.run(o32, d32, dists=f32, query="OCCLUDED")
            out[sel] = np.asarray(hit) != -1
        return out


    def intersect(
        self, origins: np.ndarray, directions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The nearest hit of each ray: ``t`` (K,) float64 (inf where nothing is hit), the
        triangle ``index`` (K,) int64 (-1 where nothing is hit) and the unnormalised geometric
        normal (K, 3) float64 in the triangle's winding order. Rays are scene-local, as for
        :meth:`occluded`."""
        org = np.asarray(origins, np.float64).reshape(-1, 3)
        dirs = np.asarray(directions, np.float64).reshape(-1, 3)
        k = len(org)
        if dirs.shape != (k, 3):
            raise IzbValueError(f"directions must have shape ({k}, 3), got {dirs.shape}")
        t = np.full(k, np.inf)
        index = np.full(k, -1, np.int64)
        normal = np.zeros((k, 3))
        if not self.triangle_count or not k:
            return t, index, normal
        for lo in range(0, k, self.chunk_size):
            sel = slice(lo, min(k, lo + self.chunk_size))
            o32 = np.ascontiguousarray(org[sel], dtype=np.float32)
            d32 = np.ascontiguousarray(dirs[sel], dtype=np.float32)
            hit = self._scene.run(o32, d32, output=1)
            prim = np.asarray(hit["primID"], np.int64)
            found = prim >= 0
            t[sel] = np.where(found, np.asarray(hit["tfar"], np.float64), np.inf)
            index[sel] = prim
            normal[sel] = np.asarray(hit["Ng"], np.float64)
        return t, index, normal


def ray_origins(res: Any, settings_ray_offset: float | None = None) -> np.ndarray:
    """(H, W, 3) float64 scene-local shadow-ray origins; NaN where background.

    The contract the GPU shares (float64 maths on the float32 inputs)::

        O = P + n * min(bias, 0.5 * n . (E - P))     # at most half-way to the camera's side
        bias = ray_offset * footprint + 1e-6 * max(|P.x|, |P.y|, |P.z|)
        footprint = eye_depth * 2 / (proj[1, 1] * H)      # world size of a pixel
        eye_depth = -(view[2, :3] @ P + view[2, :3] @ origin + view[2, 3])

    with P = ``res.position_local``, n = ``res.normal`` (unit, facing the camera), E the
    camera's scene-local position,
    ``origin`` = ``res.origin``, H the image height and ``ray_offset`` from
    ``res.settings`` unless ``settings_ray_offset`` is given.
    """
    pos = np.asarray(res.position_local, np.float32).astype(np.float64)
    nrm = np.asarray(res.normal, np.float32).astype(np.float64)
    if pos.ndim != 3 or pos.shape[2] != 3 or nrm.shape != pos.shape:
        raise IzbValueError(
            f"position_local and normal must both be (H, W, 3), got {pos.shape} and {nrm.shape}"
        )
    offset = res.settings.ray_offset if settings_ray_offset is None else settings_ray_offset
    offset = float(offset)
    view = np.asarray(res.view, np.float64)
    proj = np.asarray(res.proj, np.float64)
    origin = np.asarray(res.origin, np.float64)
    height = pos.shape[0]
    row = view[2, :3]
    eye_depth = -(pos @ row + float(row @ origin) + view[2, 3])
    footprint = eye_depth * 2.0 / (proj[1, 1] * height)
    bias = offset * footprint + RELATIVE_BIAS * np.abs(pos).max(axis=-1)
    eye = -view[:3, :3].T @ view[:3, 3] - origin
    bias = np.minimum(bias, 0.5 * np.einsum("hwc,hwc->hw", nrm, eye - pos))
    out: np.ndarray = pos + nrm * bias[..., None]
    out[~np.isfinite(pos).all(-1)] = np.nan
    return out


def shadow_rays(res: Any, light: Light, origins: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit directions (H, W, 3) towards ``light`` and tfar (H, W), scene-local.

    Directional: ``-light.direction``, tfar = inf. Spot and point:
    ``L = position - res.origin``, direction = normalize(L - O),
    tfar = |L - O| * (1 - 1e-6).
    """
    org = np.asarray(origins, np.float64)
    if isinstance(light, DirectionalLight):
        dirs = np.broadcast_to(-np.asarray(light.direction, np.float64), org.shape).copy()
        dirs[~np.isfinite(org).all(-1)] = np.nan
        return dirs, np.full(org.shape[:-1], np.inf)
    if isinstance(light, (SpotLight, PointLight)):
        to_light = np.asarray(light.position, np.float64) - np.asarray(res.origin, np.float64)
        diff = to_light - org
        dist = np.linalg.norm(diff, axis=-1)
        with np.errstate(invalid="ignore", divide="ignore"):
            dirs = diff / dist[..., None]
        return dirs, dist * (1.0 - TFAR_SHRINK)
    raise IzbValueError(
        f"light must be a DirectionalLight, SpotLight or PointLight, got {type(light).__name__}"
    )


def _check_spp(spp: int) -> int:
    if spp not in (1, 8, 16, 32):
        raise IzbValueError(f"spp must be 1, 8, 16 or 32, got {spp}")
    return spp


def _lit_bits(spp: int) -> int:
    return (1 << spp) - 1


def _eye_local(res: Any) -> np.ndarray:
    view = np.asarray(res.view, np.float64)
    eye: np.ndarray = -view[:3, :3].T @ view[:3, 3] - np.asarray(res.origin, np.float64)
    return eye


def sample_origins(res: Any, pattern: np.ndarray, rows: slice = slice(None)) -> np.ndarray:
    """(h, W, spp, 3) float64 scene-local shadow-ray origins of multi-sample pixels.

    Sample i of pixel (x, y) starts where the eye ray through image point
    (x + 0.5 + o_i.x, y + 0.5 + o_i.y) meets the tangent plane raised by the ray bias::

        S_i = E + D_i * dot(n, P' - E) / dot(n, D_i),   P' = ray_origins(res)

    (``E`` the eye, ``D_i`` the unnormalised eye ray; the GPU's frustum test is exact for
    these points). NaN where background, or where a sample's eye ray misses the plane.
    """
    from izbshadow.camera import pixel_ray_steps

    raised = ray_origins(res)[rows]
    nrm = np.asarray(res.normal, np.float64)[rows]
    height, width = np.asarray(res.position_local).shape[:2]
    base, dx, dy = pixel_ray_steps(
        np.asarray(res.view, np.float64), np.asarray(res.proj, np.float64), width, height
    )
    eye = _eye_local(res)
    ys = np.arange(height)[rows][:, None, None] + 0.5
    xs = np.arange(width)[None, :, None] + 0.5
    pattern = np.asarray(pattern, np.float64)
    u = xs + pattern[None, None, :, 0]
    v = ys + pattern[None, None, :, 1]
    dirs = base + u[..., None] * dx + v[..., None] * dy  # (h, W, spp, 3)
    plane = np.einsum("hwc,hwc->hw", nrm, raised - eye)[..., None]  # (h, W, 1)
    facing = np.einsum("hwc,hwsc->hws", nrm, dirs)
    with np.errstate(invalid="ignore", divide="ignore"):
        scale = plane / facing
    out: np.ndarray = eye + dirs * scale[..., None]
    out[~(scale > 0)] = np.nan
    return out


def visibility(
    scene: Scene,
    res: Any,
    light: Light,
    spp: int | None = None,
    *,
    embree: EmbreeScene | None = None,
    pattern: np.ndarray | None = None,
) -> np.ndarray:
    """(H, W) uint32 reference mask, laid out like the GPU's: bit i set = sample i lit.

    At 1 spp one ray per pixel from :func:`ray_origins`; at 8-32 spp one ray per sample from
    :func:`sample_origins`, with the offsets of ``pattern`` (default: ``res.settings.pattern``).
    Only ``res.valid`` pixels are cast; the others (and background) are fully lit.
    Pass ``embree`` to reuse a BVH across calls.
    """
    spp = _check_spp(int(res.settings.spp if spp is None else spp))
    if spp > 1:
        pattern = res.settings.pattern if pattern is None else np.asarray(pattern, np.float32)
        if pattern.shape != (spp, 2):
            raise IzbValueError(f"pattern must be ({spp}, 2), got {pattern.shape}")
    if embree is None:
        embree = EmbreeScene(scene)
    valid = np.asarray(res.valid, bool)
    # Rays are generated relative to res.origin; the BVH is relative to the scene's.
    shift = np.asarray(res.origin, np.float64) - embree.origin
    if spp == 1:
        origins = ray_origins(res)
        if valid.shape != origins.shape[:2]:
            raise IzbValueError(f"valid must be {origins.shape[:2]}, got {valid.shape}")
        dirs, tfar = shadow_rays(res, light, origins)
        cast = valid & np.isfinite(origins).all(-1)
        occ = embree.occluded(origins[cast] + shift, dirs[cast], tfar[cast])
        mask = np.full(valid.shape, 1, dtype=np.uint32)
        mask[cast] = np.where(occ, 0, 1).astype(np.uint32)
        return mask
    assert pattern is not None  # checked above
    mask = np.full(valid.shape, _lit_bits(spp), dtype=np.uint32)
    bits = np.uint32(1) << np.arange(spp, dtype=np.uint32)
    height, width = valid.shape
    rows_per_chunk = max(1, (1 << 20) // max(width * spp, 1))
    for top in range(0, height, rows_per_chunk):
        rows = slice(top, min(height, top + rows_per_chunk))
        if not valid[rows].any():
            continue
        origins = sample_origins(res, pattern, rows)  # (h, W, spp, 3)
        dirs, tfar = shadow_rays(res, light, origins)
        cast = valid[rows][..., None] & np.isfinite(origins).all(-1)
        occ = np.zeros(cast.shape, bool)
        occ[cast] = embree.occluded(origins[cast] + shift, dirs[cast], tfar[cast])
        lit = np.where(occ, np.uint32(0), bits).astype(np.uint32)
        mask[rows] = np.where(valid[rows], np.bitwise_or.reduce(lit, axis=-1), mask[rows])
    return mask


def _pairs(a: np.ndarray, b: np.ndarray, valid: np.ndarray, spp: int) -> tuple[np.ndarray, np.ndarray]:
    if not 1 <= int(spp) <= 32:
        raise IzbValueError(f"spp must be in [1, 32], got {spp}")
    a = np.asarray(a).astype(np.uint32)
    b = np.asarray(b).astype(np.uint32)
    valid = np.asarray(valid, bool)
    if a.shape != b.shape or a.shape != valid.shape:
        raise IzbValueError(f"masks and valid must share one shape, got {a.shape}, {b.shape}, {valid.shape}")
    bits = np.uint32(_lit_bits(int(spp)))
    return a[valid] & bits, b[valid] & bits


def agreement(a: np.ndarray, b: np.ndarray, valid: np.ndarray, spp: int = 1) -> float:
    """Fraction of valid (pixel, sample) pairs whose bits 0..spp-1 agree; 1.0 if none."""
    va, vb = _pairs(a, b, valid, spp)
    if va.size == 0:
        return 1.0
    return 1.0 - float(popcount32(va ^ vb).sum()) / (va.size * int(spp))


def mismatch_report(a: np.ndarray, b: np.ndarray, valid: np.ndarray, spp: int = 1) -> dict[str, Any]:
    """Where mask ``a`` (tested) and ``b`` (reference) disagree over valid pixels.

    Counts are (pixel, sample) pairs (= pixels at spp=1): ``mismatched``, ``leaks`` (lit
    in ``a``, shadowed in ``b``), ``false_shadows`` (shadowed in ``a``, lit in ``b``);
    ``rate`` = mismatched / (valid_pixels * spp). ``mismatched_pixels`` counts pixels
    with any differing sample.
    """
    va, vb = _pairs(a, b, valid, spp)
    diff = va ^ vb
    mismatched = int(popcount32(diff).sum())
    samples = va.size * int(spp)
    return {
        "valid_pixels": int(va.size),
        "spp": int(spp),
        "mismatched": mismatched,
        "mismatched_pixels": int(np.count_nonzero(diff)),
        "rate": mismatched / samples if samples else 0.0,
        "leaks": int(popcount32(va & ~vb & diff).sum()),
        "false_shadows": int(popcount32(~va & vb & diff).sum()),
    }
