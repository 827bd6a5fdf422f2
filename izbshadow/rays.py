"""``Settings(method="rays")``: the ray-traced peer of the IZB, for comparisons and for CPU users.

The same outputs as an IZB render (visibility, lit, valid, position, normal, colour,
counters, timings) with the visibility cast as Embree shadow rays from the G-buffer's sample
points, exactly those :func:`izbshadow.reference.visibility` casts from (1 spp:
:func:`~izbshadow.reference.ray_origins`; 8-32 spp: :func:`~izbshadow.reference.sample_origins`
with the settings' pattern and ray offset), so its masks equal the reference's bit for bit.
The GL side (G-buffer, pixel kinds, shading) is :mod:`izbshadow.pipeline.rays`.

One BVH per scene, built on the scene's first rays frame and kept for the renderer's last
:data:`BVH_CACHE_SIZE` scenes (a scene is known by identity, as the GPU copies are); each
occlusion query shares its rays over one thread per core (embreex releases the GIL while
Embree traces). Alpha-tested materials cut out as they do for the reference (and the IZB): a
thread's rays that no opaque face blocks walk the alpha-tested faces' hits on that thread.
Needs embreex: ``pip install "izbshadow[reference]"``; without it a rays
render raises :class:`RaysUnavailableError`. Never chosen for you: the IZB is the default.
"""

from __future__ import annotations

import hashlib
import os
import weakref
from collections import OrderedDict
from concurrent.futures import ThreadPoolExecutor
from importlib.util import find_spec

import numpy as np

from izbshadow import reference
from izbshadow.camera import Camera
from izbshadow.errors import IzbError
from izbshadow.lights import DirectionalLight, Light, PointLight, SpotLight
from izbshadow.pipeline.pipeline import Pipeline
from izbshadow.pipeline.rays import METHOD, Surface, plan_rays, render_rays
from izbshadow.renderer import ShadowRenderer, register_comparison_method
from izbshadow.result import RenderResult
from izbshadow.scene import Scene
from izbshadow.settings import Settings

#: Scenes whose BVHs a renderer keeps (the least recently rendered is dropped first).
BVH_CACHE_SIZE = 4
#: Fewer rays than this per thread go to Embree on the calling thread alone.
MIN_RAYS_PER_THREAD = 4096

INSTALL_HINT = 'method="rays" casts its shadow rays with Embree: pip install "izbshadow[reference]"'


class RaysUnavailableError(IzbError, ImportError):
    """``Settings(method="rays")`` needs embreex, which is not installed (or does not import)."""


class ThreadedEmbreeScene(reference.EmbreeScene):
    """:class:`~izbshadow.reference.EmbreeScene` whose occlusion queries share their rays over
    ``threads`` threads of ``pool``: the same answers, ray for ray, alpha test included (each
    thread walks its own rays' cut-out hits). ``rays`` counts the rays handed to
    :meth:`occluded`; ``skipped_hits`` (the base class's) sums every thread's walks."""

    def __init__(
        self,
        scene: Scene,
        pool: ThreadPoolExecutor,
        threads: int,
        *,
        max_skipped_hits: int = reference.MAX_SKIPPED_HITS,
        exclude_faces: np.ndarray | None = None,
    ) -> None:
        super().__init__(scene, max_skipped_hits=max_skipped_hits, exclude_faces=exclude_faces)
        self.pool = pool
        self.threads = max(1, int(threads))
        self.rays = 0

    def occluded(self, origins: np.ndarray, directions: np.ndarray, tfar: np.ndarray | float) -> np.ndarray:
        query = super().occluded
        org = np.asarray(origins).reshape(-1, 3)
        dirs = np.asarray(directions)
        count = len(org)
        self.rays += count
        if dirs.shape != org.shape or count < 2 * MIN_RAYS_PER_THREAD or self.threads == 1:
            return query(org, dirs, tfar)
        far = np.broadcast_to(np.asarray(tfar, np.float64), (count,))
        step = max(MIN_RAYS_PER_THREAD, -(-count // self.threads))
        parts = [slice(lo, min(count, lo + step)) for lo in range(0, count, step)]
        return np.concatenate(list(self.pool.map(lambda s: query(org[s], dirs[s], far[s]), parts)))


def _light_key(light: Light) -> bytes:
    """What :func:`izbshadow.reference.edge_on_faces` reads of a light."""
    if isinstance(light, DirectionalLight):
        return b"d" + np.asarray(light.direction, np.float32).tobytes()
    if isinstance(light, (PointLight, SpotLight)):
        return b"p" + np.asarray(light.position, np.float64).tobytes()
    return b"?" + repr(light).encode()  # edge_on_faces refuses it, with a typed error


class RayCaster:
    """The BVHs of one renderer's scenes and the threads their queries run on.

    A light in the plane of some faces (:func:`izbshadow.reference.edge_on_faces`) gets a BVH
    without them, kept like the others; which faces those are is kept per scene and light, so
    a frame of a known scene and light builds and computes nothing before its rays."""

    def __init__(self, pool: ThreadPoolExecutor, threads: int, size: int = BVH_CACHE_SIZE) -> None:
        self.pool = pool
        self.threads = threads
        self.size = size
        # Keyed by (scene id, the left-out faces' digest); each scene is kept beside what was
        # made for it, so its id cannot be reused while cached.
        self._bvhs: OrderedDict[tuple[int, bytes], tuple[Scene, ThreadedEmbreeScene]] = OrderedDict()
        self._edge_on: OrderedDict[tuple[int, bytes], tuple[Scene, np.ndarray]] = OrderedDict()

    def edge_on(self, scene: Scene, light: Light) -> np.ndarray:
        """:func:`izbshadow.reference.edge_on_faces` of the scene and light, kept."""
        key = (id(scene), _light_key(light))
        entry = self._edge_on.get(key)
        if entry is not None and entry[0] is scene:
            self._edge_on.move_to_end(key)
            return entry[1]
        faces = reference.edge_on_faces(scene, light)
        faces.setflags(write=False)
        self._edge_on[key] = (scene, faces)
        while len(self._edge_on) > self.size:  # as many as the BVHs: scenes are kept alive
            self._edge_on.popitem(last=False)
        return faces

    def bvh(self, scene: Scene, edge_on: np.ndarray | None = None) -> tuple[ThreadedEmbreeScene, bool]:
        """The scene's BVH without the faces ``edge_on`` marks (none by default), and whether
        it was built by this call."""
        left_out = edge_on if edge_on is not None and edge_on.any() else None
        digest = b"" if left_out is None else hashlib.sha1(np.packbits(left_out).tobytes()).digest()
        key = (id(scene), digest)
        entry = self._bvhs.get(key)
        if entry is not None and entry[0] is scene:
            self._bvhs.move_to_end(key)
            return entry[1], False
        try:
            built = ThreadedEmbreeScene(scene, self.pool, self.threads, exclude_faces=left_out)
        except ImportError as exc:
            raise RaysUnavailableError(f"{INSTALL_HINT} ({exc})") from exc
        self._bvhs[key] = (scene, built)
        while len(self._bvhs) > self.size:
            self._bvhs.popitem(last=False)
        return built, True

    def __len__(self) -> int:
        return len(self._bvhs)

    def cast(self, scene: Scene, light: Light, surface: Surface) -> tuple[np.ndarray, int]:
        """The surface's masks (:func:`izbshadow.reference.visibility`) and the rays cast."""
        edge_on = self.edge_on(scene, light)
        embree, _ = self.bvh(scene, edge_on)
        before = embree.rays
        mask = reference.visibility(scene, surface, light, embree=embree, edge_on=edge_on)
        return mask, embree.rays - before


_casters: weakref.WeakKeyDictionary[Pipeline, RayCaster] = weakref.WeakKeyDictionary()
_pool: ThreadPoolExecutor | None = None


def threads() -> int:
    """Threads each occlusion query shares its rays over: one per core this process may use."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return os.cpu_count() or 1


def shared_pool() -> ThreadPoolExecutor:
    """The threads every renderer's occlusion queries run on (made on first use)."""
    global _pool
    if _pool is None:
        _pool = ThreadPoolExecutor(threads(), thread_name_prefix="izbshadow-rays")
    return _pool


def caster_for(renderer: ShadowRenderer) -> RayCaster:
    """The renderer's ray caster (made on its first rays render, dropped with the renderer)."""
    caster = _casters.get(renderer.pipeline)
    if caster is None:
        caster = _casters[renderer.pipeline] = RayCaster(shared_pool(), threads())
        pipeline = renderer.pipeline

        def drop() -> None:
            _casters.pop(pipeline, None)  # its BVHs and scenes go too

        renderer.on_release(drop)
    return caster


def check_embreex() -> None:
    """Raise :class:`RaysUnavailableError` when embreex cannot be found."""
    if find_spec("embreex") is None:
        raise RaysUnavailableError(INSTALL_HINT)


def render_with_rays(
    renderer: ShadowRenderer, scene: Scene, camera: Camera, light: Light, settings: Settings
) -> RenderResult:
    """The view rendered with Embree shadow rays (``Settings(method="rays")``).

    ``timings_ms``: ``gbuffer`` (with the pixel kinds), ``rays`` (the surface's readback,
    the sample points and the occlusion queries; wall clock), ``shade``, ``total`` (their
    sum) and ``readback``; a frame that built its scene's BVH says how long it took in
    ``extra["bvh_build_ms"]`` (not in ``total``, as an IZB frame's scene upload is not).
    ``counters["visibility_tests"]`` is the rays cast.
    """
    check_embreex()
    caster = caster_for(renderer)
    # Before the frame: a missing embreex draws nothing.
    embree, built = caster.bvh(scene, caster.edge_on(scene, light))
    # Registered on_pipeline: the renderer keeps the caller's GL state around this.
    plan = plan_rays(renderer.pipeline, renderer.width, renderer.height, settings, light)
    result = render_rays(
        renderer.pipeline, plan, scene, camera, lambda surface: caster.cast(scene, light, surface)
    )
    if built:
        result.extra["bvh_build_ms"] = embree.build_seconds * 1e3
    return result


register_comparison_method(METHOD, render_with_rays, on_pipeline=True)
