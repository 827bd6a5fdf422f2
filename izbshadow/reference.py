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
The BVH is built lazily by the first ``run`` call. ``output=1`` gives each ray's nearest hit:
``primID`` (-1: none; counted within the geometry), ``tfar``, ``Ng`` (unnormalised, towards
the counter-clockwise side) and barycentrics ``u``, ``v`` (hit = (1 - u - v) v0 + u v1 + v v2).

Edge-on triangles (as the IZB's light raster applies it, ``glsl/common/occluder_planes.glsl``):
a triangle whose plane contains the light casts no shadow, being seen edge-on (or the light sits
on it); :func:`edge_on_faces` says which, and every shadow query here leaves them out.

Alpha test (shared/DESIGN.md, as the IZB applies it): a face whose material is alpha-tested
blocks a ray only where :meth:`izbshadow.materials.Material.blocks` says so at the hit's UV;
rays go on past the hits it cuts out (:class:`EmbreeScene`).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from izbshadow import checks
from izbshadow.errors import IzbError, IzbValueError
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
#: Alpha walk: a re-cast starts this far past a cut-out hit, times the larger |coordinate| of
#: the ray's origin and the hit (~100 float32 ulps, so the rounded origin lies past the surface).
WALK_EPSILON = 1e-5
#: A triangle is edge-on to a light (:func:`edge_on_faces`) when the light lies within this
#: fraction of the largest scene-local coordinate (of the light and the corners) of its plane,
#: or for a directional light when the plane is within this many radians of the light's
#: direction: well above float32's rounding of the light and the corners (~6e-8 of them).
EDGE_ON = checks.EDGE_ON
#: Hits one ray may walk past (cut out, or a single-sided face's back seen by the camera) before
#: :class:`AlphaWalkError`: a guard against a walk that makes no progress.
MAX_SKIPPED_HITS = 1024


class AlphaWalkError(IzbError, RuntimeError):
    """A ray walked past more see-through hits than ``EmbreeScene(max_skipped_hits=)`` allows."""


@dataclass(frozen=True)
class _Bvh:
    """One embreex scene over some of a Scene's faces."""

    rtc: Any  # embreex rtcore_scene.EmbreeScene
    mesh: Any  # its TriangleMesh, kept alive beside it
    faces: np.ndarray  # (n,) int64: the Scene's face index of each primID
    identity: bool  # faces == arange(M): primIDs are already face indices
    min_scale: float  # the walk's epsilon scale never drops below this (rays at the local origin)


def _build_bvh(
    rtcore_scene: Any, mesh_construction: Any, triangles: np.ndarray, faces: np.ndarray
) -> _Bvh | None:
    """A committed BVH over ``triangles[faces]`` ((M, 3, 3) float32, (n,) int64); None if n = 0.
    The first two are embreex's modules of those names."""
    if not len(faces):
        return None
    identity = len(faces) == len(triangles)
    tris = np.ascontiguousarray(triangles if identity else triangles[faces], dtype=np.float32)
    rtc = rtcore_scene.EmbreeScene(robust=True)
    mesh = mesh_construction.TriangleMesh(rtc, tris)
    # run() commits the BVH on first use; do it now so build_seconds covers it.
    rtc.run(np.zeros((1, 3), np.float32), np.array([[0, 0, 1]], np.float32), dists=0.0, query="OCCLUDED")
    return _Bvh(rtc, mesh, faces, identity, 1e-3 * float(np.abs(tris).max()))


# An accept rule of the walk: (primID (n,), u (n,), v (n,), Ng (n, 3), direction (n, 3)) -> (n,) bool.
_Accept = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray]


class EmbreeScene:
    """Embree BVHs over a Scene's local triangles, alpha test included; owns the embreex scenes.

    Opaque faces go in one BVH, asked one OCCLUDED query per shadow ray, so opaque scenes cost
    what they always did. Alpha-tested faces (:meth:`Scene.alpha_tested_faces`) go in a second:
    a ray that no opaque face blocks walks its nearest hits there, re-cast from just past each
    hit that :meth:`Material.blocks` lets through (the UV interpolated with Embree's
    barycentrics, uv = (1 - u - v) uv0 + u uv1 + v uv2, in float32), until one blocks. Both
    sides of every face cast shadows; :meth:`intersect` (the camera's view) also skips cut-out
    hits and the backs of faces whose material has ``double_sided=False``.

    ``build_seconds`` is the time to hand the triangles over and commit the BVHs.
    ``chunk_size`` rays go to Embree per call, which bounds the float32 copies.
    ``max_skipped_hits`` bounds the hits one ray walks past (:class:`AlphaWalkError` beyond);
    ``skipped_hits`` counts those walked past so far, over all queries. ``exclude_faces``
    ((M,) bool) leaves faces out of every query (:func:`edge_on_faces` for one light).
    """

    build_seconds: float
    skipped_hits: int

    def __init__(
        self,
        scene: Scene,
        *,
        chunk_size: int = DEFAULT_CHUNK,
        max_skipped_hits: int = MAX_SKIPPED_HITS,
        exclude_faces: np.ndarray | None = None,
    ) -> None:
        try:
            from embreex import mesh_construction, rtcore_scene
        except ImportError as exc:
            raise ImportError(_INSTALL_HINT) from exc
        if int(chunk_size) < 1:
            raise IzbValueError(f"chunk_size must be >= 1 ray, got {chunk_size}")
        if int(max_skipped_hits) < 0:
            raise IzbValueError(f"max_skipped_hits must be >= 0, got {max_skipped_hits}")
        self.chunk_size = int(chunk_size)
        self.max_skipped_hits = int(max_skipped_hits)
        self.origin = np.asarray(scene.origin, np.float64)
        self.triangle_count = scene.triangle_count
        self.scene_name = scene.name
        self.skipped_hits = 0
        self._lock = threading.Lock()  # skipped_hits is summed from ThreadedEmbreeScene's threads
        self._materials = scene.materials
        face_material = scene.face_materials.astype(np.int64)
        tested = scene.alpha_tested_faces()
        single_sided = ~np.array([m.double_sided for m in scene.materials], bool)[face_material]
        kept = np.ones(len(tested), bool)
        #: The faces left out (``exclude_faces``, copied), or None.
        self.excluded_faces: np.ndarray | None = None
        if exclude_faces is not None:
            excluded = np.array(exclude_faces, bool)
            if excluded.shape != kept.shape:
                raise IzbValueError(f"exclude_faces must be ({len(kept)},) bool, got {excluded.shape}")
            kept = ~excluded
            self.excluded_faces = excluded
        opaque_faces = np.flatnonzero(~tested & kept)
        alpha_faces = np.flatnonzero(tested & kept)
        #: Faces in the alpha-tested BVH (the see-through kind).
        self.alpha_triangle_count = len(alpha_faces)
        start = time.perf_counter()
        self._opaque: _Bvh | None = None
        self._alpha: _Bvh | None = None
        if self.triangle_count:
            tris = scene.triangles_local()
            self._opaque = _build_bvh(rtcore_scene, mesh_construction, tris, opaque_faces)
            self._alpha = _build_bvh(rtcore_scene, mesh_construction, tris, alpha_faces)
        self.build_seconds = time.perf_counter() - start
        # Per primID of each BVH: what the walk's accept rules look up.
        opaque_single = single_sided[opaque_faces]
        self._opaque_single_sided: np.ndarray | None = opaque_single if opaque_single.any() else None
        self._alpha_single_sided = single_sided[alpha_faces]
        self._alpha_material = face_material[alpha_faces]
        self._alpha_uv: np.ndarray | None = None  # (A, 3, 2) float32 corner UVs
        if scene.uvs is not None and len(alpha_faces):
            self._alpha_uv = np.asarray(scene.uvs, np.float32)[scene.faces[alpha_faces].astype(np.int64)]

    @property
    def alpha_tested(self) -> bool:
        """Whether any face is alpha-tested (the queries then walk the second BVH)."""
        return self._alpha is not None

    def occluded(self, origins: np.ndarray, directions: np.ndarray, tfar: np.ndarray | float) -> np.ndarray:
        """(K,) bool: True where a triangle that blocks light lies at t in [0, tfar) along the ray.

        ``origins``, ``directions``: (K, 3), scene-local; ``tfar``: scalar or (K,).
        Rays with a non-finite origin or direction, or tfar <= 0, count as unoccluded. An
        alpha-tested triangle blocks where its alpha at the hit passes its material's cutoff.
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
            blocked = np.zeros(len(sel), bool)
            if self._opaque is not None:
                o32 = np.ascontiguousarray(org[sel], dtype=np.float32)
                d32 = np.ascontiguousarray(dirs[sel], dtype=np.float32)
                f32 = far[sel].astype(np.float32)
                f32 = np.nextafter(f32, np.float32(0))  # Embree's [tnear, tfar] -> [0, tfar)
                hit = self._opaque.rtc.run(o32, d32, dists=f32, query="OCCLUDED")
                blocked = np.asarray(hit) != -1
            if self._alpha is not None and not blocked.all():
                rest = sel[~blocked]
                _, face, _ = self._walk(
                    self._alpha, org[rest], dirs[rest], far[rest], self._blocks, open_end=True
                )
                blocked[~blocked] = face >= 0
            out[sel] = blocked
        return out

    def intersect(
        self, origins: np.ndarray, directions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The nearest hit of each ray that the camera sees: ``t`` (K,) float64 (inf where
        nothing is hit), the Scene's face ``index`` (K,) int64 (-1 where nothing is hit) and the
        unnormalised geometric normal (K, 3) float64 in the triangle's winding order. Rays are
        scene-local, as for :meth:`occluded`. Hits that the alpha test cuts out, and the backs
        of faces whose material has ``double_sided=False`` (a hit whose normal . direction > 0),
        are passed through."""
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
            if self._opaque is not None and self._opaque_single_sided is None:
                o32 = np.ascontiguousarray(org[sel], dtype=np.float32)
                d32 = np.ascontiguousarray(dirs[sel], dtype=np.float32)
                hit = self._opaque.rtc.run(o32, d32, output=1)
                prim = np.asarray(hit["primID"], np.int64)
                found = prim >= 0
                t[sel] = np.where(found, np.asarray(hit["tfar"], np.float64), np.inf)
                index[sel] = prim if self._opaque.identity else np.where(found, self._opaque.faces[prim], -1)
                normal[sel] = np.asarray(hit["Ng"], np.float64)
            elif self._opaque is not None:
                far = np.full(sel.stop - sel.start, np.inf)
                t[sel], index[sel], normal[sel] = self._walk(
                    self._opaque, org[sel], dirs[sel], far, self._opaque_seen, open_end=False
                )
            if self._alpha is not None:
                # Only alpha hits nearer than the opaque one matter.
                ta, ia, na = self._walk(
                    self._alpha, org[sel], dirs[sel], t[sel], self._alpha_seen, open_end=False
                )
                nearer = ta < t[sel]
                t[sel] = np.where(nearer, ta, t[sel])
                index[sel] = np.where(nearer, ia, index[sel])
                normal[sel] = np.where(nearer[:, None], na, normal[sel])
        return t, index, normal

    def nearest_blocker(
        self, origins: np.ndarray, directions: np.ndarray, tfar: np.ndarray | float
    ) -> tuple[np.ndarray, np.ndarray]:
        """The nearest face that blocks light along each ray in [0, tfar): ``t`` (K,) float64
        (inf where none) and the Scene's face index (K,) int64 (-1 where none). Both sides of
        every face block; alpha-tested faces only where their alpha passes. Rays with a
        non-finite origin or direction count as unblocked."""
        org = np.asarray(origins, np.float64).reshape(-1, 3)
        dirs = np.asarray(directions, np.float64).reshape(-1, 3)
        k = len(org)
        if dirs.shape != (k, 3):
            raise IzbValueError(f"directions must have shape ({k}, 3), got {dirs.shape}")
        far = np.broadcast_to(np.asarray(tfar, np.float64), (k,)).copy()
        t = np.full(k, np.inf)
        face = np.full(k, -1, np.int64)
        ok = np.flatnonzero(np.isfinite(org).all(1) & np.isfinite(dirs).all(1) & (far > 0))
        for lo in range(0, len(ok), self.chunk_size):
            sel = ok[lo : lo + self.chunk_size]
            if self._opaque is not None:
                o32 = np.ascontiguousarray(org[sel], dtype=np.float32)
                d32 = np.ascontiguousarray(dirs[sel], dtype=np.float32)
                f32 = np.nextafter(far[sel].astype(np.float32), np.float32(0))
                hit = self._opaque.rtc.run(o32, d32, dists=f32, output=1)
                prim = np.asarray(hit["primID"], np.int64)
                found = prim >= 0
                t[sel] = np.where(found, np.asarray(hit["tfar"], np.float64), np.inf)
                faces = prim if self._opaque.identity else np.where(found, self._opaque.faces[prim], -1)
                face[sel] = np.where(found, faces, -1)
            if self._alpha is not None:
                reach = np.minimum(t[sel], far[sel])
                ta, fa, _ = self._walk(self._alpha, org[sel], dirs[sel], reach, self._blocks, open_end=True)
                nearer = fa >= 0
                t[sel] = np.where(nearer, ta, t[sel])
                face[sel] = np.where(nearer, fa, face[sel])
        return t, face

    def _walk(
        self,
        bvh: _Bvh,
        org: np.ndarray,
        dirs: np.ndarray,
        far: np.ndarray,
        accept: _Accept,
        *,
        open_end: bool,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The nearest hit in ``bvh`` along each ray that ``accept`` takes, walking past the others.

        ``org``, ``dirs``: (K, 3) float64; ``far``: (K,) float64, hits at t <= far (< far with
        ``open_end``). Returns t (K,) float64 (inf: none), the Scene's face index (K,) int64
        (-1: none) and Embree's geometric normal (K, 3) float64. embreex has no tnear, so each
        re-cast moves the origin just past the hit and shortens tfar by as much.
        """
        k = len(org)
        t_out = np.full(k, np.inf)
        face_out = np.full(k, -1, np.int64)
        normal_out = np.zeros((k, 3))
        offset = np.zeros(k)  # t already walked past, along the float64 ray
        last = np.full(k, -1, np.int64)  # primID last walked past
        grow = np.ones(k)  # step multiplier: doubles while the walk re-hits the same face
        length = np.linalg.norm(dirs, axis=1)
        active = np.arange(k)
        skipped = 0
        for _ in range(self.max_skipped_hits + 1):
            if not active.size:
                break
            o32 = np.ascontiguousarray(org[active] + dirs[active] * offset[active, None], dtype=np.float32)
            d = dirs[active]
            f32 = (far[active] - offset[active]).astype(np.float32)
            if open_end:
                f32 = np.nextafter(f32, np.float32(0))
            hit = bvh.rtc.run(o32, np.ascontiguousarray(d, dtype=np.float32), dists=f32, output=1)
            prim = np.asarray(hit["primID"], np.int64)
            t_hit = np.asarray(hit["tfar"], np.float64)
            ng = np.asarray(hit["Ng"], np.float64)
            found = prim >= 0
            # A ray crosses a face's plane once: meeting the last face again is rounding, not a hit.
            again = found & (prim == last[active])
            test = found & ~again
            taken = np.zeros(len(active), bool)
            if test.any():
                u = np.asarray(hit["u"], np.float32)[test]
                v = np.asarray(hit["v"], np.float32)[test]
                taken[test] = accept(prim[test], u, v, ng[test], d[test])
            done = active[taken]
            t_out[done] = offset[done] + t_hit[taken]
            face_out[done] = bvh.faces[prim[taken]]
            normal_out[done] = ng[taken]
            step = found & ~taken
            skipped += int(np.count_nonzero(test & ~taken))
            moving = active[step]
            hit_point = o32[step].astype(np.float64) + d[step] * t_hit[step, None]
            scale = np.maximum(
                np.abs(o32[step]).max(axis=1, initial=0.0), np.abs(hit_point).max(axis=1, initial=0.0)
            )
            grow[moving] = np.where(again[step], 2.0 * grow[moving], 1.0)
            with np.errstate(divide="ignore", invalid="ignore"):
                advance = WALK_EPSILON * np.maximum(scale, bvh.min_scale) * grow[moving] / length[moving]
            offset[moving] += t_hit[step] + advance
            last[moving] = prim[step]
            active = moving[far[moving] - offset[moving] > 0]
        with self._lock:
            self.skipped_hits += skipped
        if active.size:
            raise AlphaWalkError(
                f"{active.size} rays of scene {self.scene_name!r} met more than {self.max_skipped_hits} "
                "see-through hits each (alpha-tested faces cut out there, or backs of single-sided "
                "faces); pass EmbreeScene(..., max_skipped_hits=) a larger limit, or look for many "
                "alpha-tested faces stacked in one place"
            )
        return t_out, face_out, normal_out

    def _blocks(
        self, prim: np.ndarray, u: np.ndarray, v: np.ndarray, ng: np.ndarray, dirs: np.ndarray
    ) -> np.ndarray:
        """The alpha test at hits on alpha-BVH faces ``prim`` (n,) with barycentrics u, v (n,)."""
        material = self._alpha_material[prim]
        uv = None
        if self._alpha_uv is not None:
            corners = self._alpha_uv[prim]  # (n, 3, 2) float32
            bu, bv = u[:, None], v[:, None]
            uv = (np.float32(1.0) - bu - bv) * corners[:, 0] + bu * corners[:, 1] + bv * corners[:, 2]
        out = np.zeros(len(prim), bool)
        for m in np.unique(material).tolist():
            sel = material == m
            out[sel] = self._materials[m].blocks(None if uv is None else uv[sel], int(sel.sum()))
        return out

    def _opaque_seen(
        self, prim: np.ndarray, u: np.ndarray, v: np.ndarray, ng: np.ndarray, dirs: np.ndarray
    ) -> np.ndarray:
        """Whether the camera sees opaque-BVH hits: not the back of a single-sided face."""
        assert self._opaque_single_sided is not None  # only walked when some face is single-sided
        return _front_or_double(self._opaque_single_sided[prim], ng, dirs)

    def _alpha_seen(
        self, prim: np.ndarray, u: np.ndarray, v: np.ndarray, ng: np.ndarray, dirs: np.ndarray
    ) -> np.ndarray:
        """Whether the camera sees alpha-BVH hits: facing it (or double-sided) and not cut out."""
        seen = _front_or_double(self._alpha_single_sided[prim], ng, dirs)
        if seen.any():
            seen[seen] = self._blocks(prim[seen], u[seen], v[seen], ng[seen], dirs[seen])
        return seen


def _front_or_double(single_sided: np.ndarray, ng: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    """(n,) bool: hits the camera sees; Embree's Ng points to the counter-clockwise (GL front)
    side, so a ray with Ng . d > 0 meets the back."""
    back = single_sided & (np.einsum("ij,ij->i", ng, dirs) > 0.0)
    seen: np.ndarray = ~back
    return seen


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


def edge_on_faces(scene: Scene, light: Light) -> np.ndarray:
    """(M,) bool: the faces whose plane contains ``light`` (within :data:`EDGE_ON`), which cast
    no shadow from it: seen edge-on, a triangle's shadow has no area.

    Computed in float64 from what the GPU is given: the float32 scene-local corners, and the
    light's float32 scene-local position (or its direction)."""
    if not scene.triangle_count:
        return np.zeros(0, bool)
    tri = scene.triangles_local().astype(np.float64)
    a = tri[:, 0]
    normal = np.cross(tri[:, 1] - a, tri[:, 2] - a)
    if isinstance(light, DirectionalLight):
        direction = np.asarray(light.direction, np.float32).astype(np.float64)
        return np.asarray(np.abs(normal @ direction) <= EDGE_ON * np.abs(normal).max(axis=1), bool)
    if not isinstance(light, (SpotLight, PointLight)):
        raise IzbValueError(
            f"light must be a DirectionalLight, SpotLight or PointLight, got {type(light).__name__}"
        )
    position = np.asarray(light.position, np.float64) - np.asarray(scene.origin, np.float64)
    return checks.edge_on_to_point(tri, position.astype(np.float32).astype(np.float64))


def leaves_out_exactly(embree: EmbreeScene, faces: np.ndarray) -> bool:
    """Whether ``embree`` leaves out exactly ``faces`` ((M,) bool; none when none is set)."""
    excluded = embree.excluded_faces
    if excluded is None or not excluded.any():
        return not faces.any()
    return bool(np.array_equal(excluded, faces))


def _for_light(
    scene: Scene, light: Light, embree: EmbreeScene | None, edge_on: np.ndarray | None = None
) -> EmbreeScene:
    """A BVH for ``light``'s shadow rays: ``embree`` where it leaves out just the faces edge-on
    to the light (``edge_on``: :func:`edge_on_faces`, computed when not given), else a new one
    that does."""
    if edge_on is None:
        edge_on = edge_on_faces(scene, light)
    else:
        edge_on = np.asarray(edge_on)
        if edge_on.dtype != bool or edge_on.shape != (scene.triangle_count,):
            raise IzbValueError(
                f"edge_on must be ({scene.triangle_count},) bool, edge_on_faces(scene, light), "
                f"got {edge_on.dtype} {edge_on.shape}"
            )
    if embree is None:
        return EmbreeScene(scene, exclude_faces=edge_on if edge_on.any() else None)
    if leaves_out_exactly(embree, edge_on):
        return embree
    return EmbreeScene(
        scene,
        chunk_size=embree.chunk_size,
        max_skipped_hits=embree.max_skipped_hits,
        exclude_faces=edge_on if edge_on.any() else None,
    )


def occluders(
    scene: Scene, res: Any, light: Light, embree: EmbreeScene | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Who casts each shadow, by Embree: from each valid pixel's shadow-ray origins
    (:func:`ray_origins` at 1 spp, :func:`sample_origins` at 8-32 spp) towards ``light``, each
    ray's nearest blocking face's object and distance, reduced per pixel as
    :func:`izbshadow.attribution.pixel_occluders` does. Returns ``occluder`` (H, W) int32,
    ``occluder_distance`` (H, W) float32 and ``occluder_samples`` (H, W) int32: the truth
    ``Settings(occluders=True)`` is tested against."""
    from izbshadow.attribution import pixel_occluders

    embree = _for_light(scene, light, embree)
    valid = np.asarray(res.valid, bool)
    if valid.ndim != 2:
        raise IzbValueError("reference.occluders takes one light's result: pass each of res.lights")
    spp = int(res.settings.spp)
    shift = np.asarray(res.origin, np.float64) - embree.origin
    origins = ray_origins(res)[:, :, None, :] if spp == 1 else sample_origins(res, res.settings.pattern)
    dirs, tfar = shadow_rays(res, light, origins)
    cast = valid[..., None] & np.isfinite(origins).all(-1)
    t = np.full(cast.shape, np.inf)
    face = np.full(cast.shape, -1, np.int64)
    t[cast], face[cast] = embree.nearest_blocker(origins[cast] + shift, dirs[cast], tfar[cast])
    lookup = np.append(scene.face_objects.astype(np.int32), np.int32(-1))
    objects = lookup[np.where(face >= 0, face, -1)]
    return pixel_occluders(objects, t)


def _check_spp(spp: int) -> int:
    if spp not in (1, 8, 16, 32):
        raise IzbValueError(f"spp must be 1, 8, 16 or 32, got {spp}")
    return spp


def _lit_bits(spp: int) -> int:
    return (1 << spp) - 1


def _finite_points(points: np.ndarray) -> np.ndarray:
    """(..., 3) -> (...) bool, ``np.isfinite(points).all(-1)`` without a reduction over the
    short last axis."""
    x, y, z = (points[..., axis] for axis in range(3))
    finite: np.ndarray = np.isfinite(x) & np.isfinite(y) & np.isfinite(z)
    return finite


def _lit_masks(lit: np.ndarray) -> np.ndarray:
    """(..., spp) bool -> (...) uint32 with bit i set where sample i is lit: packed 8 samples
    a byte (a reduction over the short last axis would cost several times as long)."""
    packed = np.packbits(lit, axis=-1, bitorder="little")  # (..., spp / 8) uint8
    words = np.zeros((*lit.shape[:-1], 4), np.uint8)
    words[..., : packed.shape[-1]] = packed
    masks: np.ndarray = words.view("<u4")[..., 0]
    return masks


def _eye_local(res: Any) -> np.ndarray:
    view = np.asarray(res.view, np.float64)
    eye: np.ndarray = -view[:3, :3].T @ view[:3, 3] - np.asarray(res.origin, np.float64)
    return eye


def sample_origins(
    res: Any, pattern: np.ndarray, rows: slice = slice(None), *, raised: np.ndarray | None = None
) -> np.ndarray:
    """(h, W, spp, 3) float64 scene-local shadow-ray origins of multi-sample pixels.

    Sample i of pixel (x, y) starts where the eye ray through image point
    (x + 0.5 + o_i.x, y + 0.5 + o_i.y) meets the tangent plane raised by the ray bias::

        S_i = E + D_i * dot(n, P' - E) / dot(n, D_i),   P' = ray_origins(res)

    (``E`` the eye, ``D_i`` the unnormalised eye ray; the GPU's frustum test is exact for
    these points). NaN where background, or where a sample's eye ray misses the plane.
    ``raised``: ``ray_origins(res)`` when the caller has it (whole image, (H, W, 3)), so a
    loop over row chunks computes it once.
    """
    from izbshadow.camera import pixel_ray_steps

    raised = (ray_origins(res) if raised is None else raised)[rows]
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
    edge_on: np.ndarray | None = None,
) -> np.ndarray:
    """(H, W) uint32 reference mask, laid out like the GPU's: bit i set = sample i lit.

    At 1 spp one ray per pixel from :func:`ray_origins`; at 8-32 spp one ray per sample from
    :func:`sample_origins`, with the offsets of ``pattern`` (default: ``res.settings.pattern``).
    Only ``res.valid`` pixels are cast; the others (and background) are fully lit.
    Alpha-tested faces block only where their alpha passes (:class:`EmbreeScene`), and faces
    edge-on to the light never block (:func:`edge_on_faces`).
    Pass ``embree`` to reuse a BVH across calls (one built with ``exclude_faces`` set to the
    light's edge-on faces serves that light), and ``edge_on`` (:func:`edge_on_faces` of this
    scene and light) when you have it.
    """
    if np.ndim(res.valid) != 2:
        raise IzbValueError(
            "reference.visibility takes one light's result; this one has several "
            "(render(..., lights=[...])): pass each of res.lights with its light"
        )
    spp = _check_spp(int(res.settings.spp if spp is None else spp))
    if spp > 1:
        pattern = res.settings.pattern if pattern is None else np.asarray(pattern, np.float32)
        if pattern.shape != (spp, 2):
            raise IzbValueError(f"pattern must be ({spp}, 2), got {pattern.shape}")
    embree = _for_light(scene, light, embree, edge_on)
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
    height, width = valid.shape
    raised = ray_origins(res)
    rows_per_chunk = max(1, (1 << 20) // max(width * spp, 1))
    for top in range(0, height, rows_per_chunk):
        rows = slice(top, min(height, top + rows_per_chunk))
        if not valid[rows].any():
            continue
        origins = sample_origins(res, pattern, rows, raised=raised)  # (h, W, spp, 3)
        cast = valid[rows][..., None] & _finite_points(origins)
        occ = np.zeros(cast.shape, bool)
        starts = origins[cast] + shift
        if isinstance(light, DirectionalLight):
            # shadow_rays' values without its arrays: one direction, no end.
            towards = np.broadcast_to(-np.asarray(light.direction, np.float64), starts.shape)
            occ[cast] = embree.occluded(starts, towards, np.inf)
        else:
            dirs, tfar = shadow_rays(res, light, origins)
            occ[cast] = embree.occluded(starts, dirs[cast], tfar[cast])
        mask[rows] = np.where(valid[rows], _lit_masks(~occ), mask[rows])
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
