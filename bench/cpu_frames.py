"""Whole frames on a CPU: izbshadow against the ray-traced pipeline a skilled user would write.

For each scene, size and spp, in one run on one machine: the median wall time of a whole
izbshadow frame (``ShadowRenderer.render``, readback included), and of an Embree pipeline over
a BVH built once per scene (not timed): primary rays through the pixel centres, then occlusion
rays towards the light from the valid hits only (1 spp: one per pixel; 8-32 spp: one per
sample, from the tangent-plane sample points of shared/DESIGN.md, section 4, with the IZB's
sample pattern and ray offset). Also how often the two agree on pixels where both see the
same surface. A third column times izbshadow's own ray-traced peer, ``Settings(method="rays")``
(the G-buffer and shading of the IZB, Embree shadow rays from its sample points, the BVH
reused), with its masks' agreement with the IZB's. Writes bench/results/cpu_frames.json and
the "cpu_frames" section of docs/benchmarks.md.

Both sides use every core: llvmpipe its threads, the Embree pipeline one thread per core, each
casting a share of every query's rays. Benchmark on a quiet machine.

    python bench/cpu_frames.py
    python bench/cpu_frames.py --sizes 320x240 --spps 1 --scenes wires --repeats 2 --no-docs
"""

from __future__ import annotations

import os
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np
from _common import (
    bench_parser,
    device_line,
    device_summary,
    make_payload,
    markdown_table,
    median,
    parse_size,
    publish,
    republish,
    timed,
    update_docs_section,
)

import izbshadow as izb
from izbshadow import reference, scenes
from izbshadow.camera import pixel_ray_steps
from izbshadow.scenes.meshes import from_mesh_file, shared_scenes_dir

SCENES = ["ground_sphere", "wires", "hairball", "grass", "sunset_city", "terrain", "own"]
SIZES = "320x240,640x480,1920x1080"
SPPS = "1,32"
# The scene of our own: a scanned mesh (shared/scenes/bunny.ply) on a ground plane.
OWN_MESH = "bunny.ply"
# The resolved Settings each case reports.
REPORTED_SETTINGS = ("cascades", "light_resolution", "light_walk", "outputs")


def load_scene(name: str) -> Any:
    if name != "own":
        return scenes.get(name)
    folder = shared_scenes_dir()
    if folder is None or not (folder / OWN_MESH).exists():
        raise SystemExit(f"the 'own' scene needs ../shared/scenes/{OWN_MESH}; leave it out of --scenes")
    return from_mesh_file(folder / OWN_MESH)


class EmbreePipeline:
    """Primary rays, then shadow rays from the hits, over one BVH built for the scene: lean
    float32 numpy around embreex, occlusion queries only for the pixels that face the light,
    the rays of each query shared out over one thread per core (embreex releases the GIL)."""

    def __init__(self, scene: izb.Scene, threads: int | None = None) -> None:
        from embreex import mesh_construction, rtcore_scene

        self.threads = threads or os.cpu_count() or 1
        self.pool = ThreadPoolExecutor(self.threads)
        self.origin = np.asarray(scene.origin, np.float64)
        self.bvh = rtcore_scene.EmbreeScene()
        self.mesh = mesh_construction.TriangleMesh(
            self.bvh, np.ascontiguousarray(scene.triangles_local(), np.float32)
        )
        # The first query commits the BVH: do it here, outside the timed frames.
        self.bvh.run(np.zeros((1, 3), np.float32), np.ones((1, 3), np.float32), query="OCCLUDED")

    def occluded(self, origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """(K,) bool: the ray meets a triangle (to infinity)."""
        parts = self._parts(len(origins))
        runs = self.pool.map(lambda s: self.bvh.run(origins[s], directions[s], query="OCCLUDED"), parts)
        return np.concatenate([np.asarray(r) != -1 for r in runs]) if parts else np.zeros(0, bool)

    def nearest(self, origins: np.ndarray, directions: np.ndarray) -> dict[str, np.ndarray]:
        """embreex's hit record (primID, tfar, Ng, ...) of each ray."""
        parts = self._parts(len(origins))
        runs = list(self.pool.map(lambda s: self.bvh.run(origins[s], directions[s], output=1), parts))
        return {key: np.concatenate([r[key] for r in runs]) for key in runs[0]}

    def _parts(self, rays: int) -> list[slice]:
        step = -(-rays // self.threads)
        return [slice(lo, min(rays, lo + step)) for lo in range(0, rays, step)] if rays else []

    def close(self) -> None:
        self.pool.shutdown()

    def frame(
        self, camera: izb.Camera, light: izb.DirectionalLight, settings: izb.Settings, size: tuple[int, int]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(H, W) uint32 visibility masks like RenderResult.visibility (bit i = sample i lit), the
        (H, W, 3) scene-local surface points seen (NaN: none), and the (H, W) valid pixels."""
        width, height = size
        proj = camera.projection(width / height, 0.1, 1000.0)  # only the ray directions matter
        base, dx, dy = (v.astype(np.float32) for v in pixel_ray_steps(camera.view, proj, width, height))
        eye = (camera.eye - self.origin).astype(np.float32)
        xs = np.arange(width, dtype=np.float32) + 0.5
        ys = np.arange(height, dtype=np.float32) + 0.5
        dirs = (base + xs[None, :, None] * dx + ys[:, None, None] * dy).reshape(-1, 3)
        eyes = np.empty_like(dirs)
        eyes[:] = eye
        hit = self.nearest(eyes, dirs)
        seen = np.flatnonzero(hit["primID"] >= 0)
        d = dirs[seen]
        p = eye + d * hit["tfar"][seen, None]
        n = hit["Ng"][seen]
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        n[np.einsum("ij,ij->i", n, d) > 0] *= -1.0  # facing the camera, as the G-buffer stores it
        to_light = (-np.asarray(light.direction, np.float64)).astype(np.float32)
        facing = n @ to_light > 0
        pixels, p, n, d = seen[facing], p[facing], n[facing], d[facing]
        # The IZB's shadow-ray origin: off the surface by ray_offset pixel footprints, at most
        # half-way to the camera's side.
        forward = -camera.view[2, :3].astype(np.float32)
        footprint = ((p - eye) @ forward) * np.float32(2.0 / (proj[1, 1] * height))
        bias = np.minimum(settings.ray_offset * footprint, 0.5 * np.einsum("ij,ij->i", n, eye - p))
        raised = p + n * bias[:, None]
        spp = settings.spp
        lit = np.full(height * width, (1 << spp) - 1 if spp < 32 else 0xFFFFFFFF, np.uint32)
        # Sample i of a pixel: where the eye ray through its image point (the pixel centre's ray
        # plus the offset's steps) meets the raised tangent plane.
        offsets = settings.pattern.astype(np.float32)
        steps = offsets[:, :1] * dx + offsets[:, 1:] * dy  # (spp, 3)

        def lost_samples(part: slice) -> np.ndarray:
            """Bits of the samples of pixels ``part`` whose shadow rays are blocked."""
            if spp == 1:
                origins = raised[part]
            else:
                rays = d[part, None, :] + steps[None]  # (K, spp, 3)
                plane = np.einsum("ij,ij->i", n[part], raised[part] - eye)[:, None]
                scale = plane / (np.einsum("ij,ij->i", n[part], d[part])[:, None] + n[part] @ steps.T)
                rays *= scale[..., None]
                rays += eye
                origins = rays.reshape(-1, 3)
            towards = np.empty_like(origins)
            towards[:] = to_light
            blocked = np.asarray(self.bvh.run(origins, towards, query="OCCLUDED")) != -1
            packed = np.packbits(blocked.reshape(-1, spp), axis=1, bitorder="little")
            if spp == 1:
                return packed[:, 0].astype(np.uint32)
            return np.ascontiguousarray(packed).view(np.uint32)[:, 0] if spp == 32 else _to_uint32(packed)

        parts = self._parts(len(pixels))
        if parts:
            lit[pixels] &= ~np.concatenate(list(self.pool.map(lost_samples, parts)))
        position = np.full((height * width, 3), np.nan)
        position[seen] = eye + dirs[seen] * hit["tfar"][seen, None]
        valid = np.zeros(height * width, bool)
        valid[pixels] = True
        return lit.reshape(height, width), position.reshape(height, width, 3), valid.reshape(height, width)


def _to_uint32(packed: np.ndarray) -> np.ndarray:
    """(K, B) little-endian bytes of sample bits (B < 4) as (K,) uint32."""
    wide = np.zeros((len(packed), 4), np.uint8)
    wide[:, : packed.shape[1]] = packed
    return wide.view(np.uint32)[:, 0]


def measure(fn: Any, repeats: int) -> tuple[float, Any]:
    """Median seconds of ``repeats`` calls after one untimed call, and the last result."""
    fn()
    times, out = timed(fn, repeats)
    return median(times) / 1e3, out


def run_case(
    renderer: izb.ShadowRenderer,
    ps: Any,
    embree: EmbreePipeline,
    size: tuple[int, int],
    spp: int,
    repeats: int,
) -> dict[str, Any]:
    renderer.resize(*size)
    # Timed as the Embree pipeline delivers its frame: the masks (visibility, valid) read back.
    settings = izb.Settings(spp=spp, outputs=())
    izb_s, timed_res = measure(lambda: renderer.render(ps.scene, ps.camera, ps.light, settings), repeats)
    # One more frame, untimed, with the positions the agreement compares.
    res = renderer.render(ps.scene, ps.camera, ps.light, settings.replace(outputs=("position",)))
    resolved = res.settings
    ray_s, (mask, position, valid) = measure(
        lambda: embree.frame(ps.camera, ps.light, resolved, size), repeats
    )
    # izbshadow's own ray-traced method over the same G-buffer (its BVH built by the untimed call).
    rays_settings = settings.replace(method="rays")
    rays_s, rays = measure(lambda: renderer.render(ps.scene, ps.camera, ps.light, rays_settings), repeats)
    rays_agree = reference.agreement(res.visibility, rays.visibility, res.valid & rays.valid, spp)
    # Pixels where both see the same point of a surface that faces the light.
    same = np.linalg.norm(np.nan_to_num(res.position_local - position), axis=-1) < 1e-4 * ps.scene.diagonal
    both = res.valid & valid & same
    agree = reference.agreement(res.visibility, mask, both, spp) if both.any() else 1.0
    return {
        "size": f"{size[0]}x{size[1]}",
        "spp": spp,
        "izbshadow_ms": izb_s * 1e3,
        "embree_ms": ray_s * 1e3,
        "embree_over_izbshadow": ray_s / izb_s,
        "agreement": agree,
        "rays_ms": rays_s * 1e3,
        "rays_over_izbshadow": rays_s / izb_s,
        "rays_agreement": rays_agree,
        "timings_ms": timed_res.timings_ms,
        "rays_timings_ms": rays.timings_ms,
        "settings": {k: timed_res.settings.as_dict()[k] for k in REPORTED_SETTINGS},
    }


def docs_section(payload: dict[str, Any]) -> None:
    rows = [
        [
            case["scene"],
            case["triangles"],
            case["size"],
            case["spp"],
            f"{case['izbshadow_ms']:.0f}",
            f"{case['embree_ms']:.0f}",
            f"{case['embree_over_izbshadow']:.2f}",
            f"{case['agreement'] * 100:.2f} %",
            f"{case['rays_ms']:.0f}" if "rays_ms" in case else "–",
            f"{case['rays_over_izbshadow']:.2f}" if "rays_ms" in case else "–",
            f"{case['rays_agreement'] * 100:.2f} %" if "rays_ms" in case else "–",
        ]
        for case in payload["cases"]
    ]
    table = markdown_table(
        [
            "scene",
            "triangles",
            "size",
            "spp",
            "izbshadow ms",
            "Embree ms",
            "Embree ÷ izbshadow",
            "agree",
            'method="rays" ms',
            "rays ÷ izbshadow",
            "rays agree",
        ],
        rows,
    )
    passes = ["gbuffer", "bounds", "build_izb", "zcull", "light_raster", "shade", "readback"]
    where = markdown_table(
        ["scene", "size", "spp", "walk", *passes, "frame"],
        [
            [
                case["scene"],
                case["size"],
                case["spp"],
                f"{case['settings']['cascades']} {case['settings']['light_walk']}",
                *(f"{case['timings_ms'].get(p, 0.0):.0f}" for p in passes),
                f"{case['izbshadow_ms']:.0f}",
            ]
            for case in payload["cases"]
            if case["size"] in ("320x240", "1920x1080")
        ],
    )
    body = (
        "### Whole frames on a CPU against an Embree pipeline (BVH reused)\n\n"
        f"{device_line(payload['device'])}; `{payload['command']}`. Median wall time per frame "
        "(izbshadow: `render()` with readback; Embree: primary rays, then occlusion rays from the "
        f"valid hits, one per sample, on {payload['embree_threads']} threads; "
        '`Settings(method="rays")`: izbshadow\'s G-buffer and shading with Embree shadow rays from '
        "its sample points, the reference's maths, its BVH reused). Ratio > 1: izbshadow is "
        "faster. Agreement: "
        "samples of the pixels where both see the same point of a surface facing the light "
        "(rays: the IZB's masks against the rays', over the pixels both find valid). Both "
        "sides deliver the masks: izbshadow renders with `Settings(outputs=())` (the agreement "
        "comes from one more, untimed frame that also reads positions).\n\n"
        + table
        + "\n\n#### Where the time goes\n\n"
        "The timed izbshadow frames above, per pass (ms, the last frame's wall clock after "
        "`ctx.finish()`; *walk*: the cascades and light walk `Settings()` chose; `zcull` is the "
        "raster's z-cull prepass, `light_raster` the light-space pass whichever walk runs it).\n\n" + where
    )
    update_docs_section("cpu_frames", body)


def main(argv: list[str] | None = None) -> int:
    parser = bench_parser(
        __doc__,
        size=None,
        scenes=SCENES,
        repeats=3,
        quick=("--sizes", "160x120", "--spps", "1"),
    )
    parser.add_argument("--sizes", default=SIZES, help=f"comma-separated WxH (default {SIZES})")
    parser.add_argument("--spps", default=SPPS, help=f"comma-separated samples per pixel (default {SPPS})")
    args = parser.parse_args(argv)
    if args.docs_only:
        return republish("cpu_frames", None, docs_section)
    sizes = [parse_size(s) for s in args.sizes.split(",")]
    spps = [int(s) for s in args.spps.split(",")]
    cases = []
    with izb.ShadowRenderer(*sizes[0]) as renderer:
        device = device_summary(renderer.device_info)
        for name in args.scenes.split(","):
            ps = load_scene(name)
            embree = EmbreePipeline(ps.scene)
            threads = embree.threads
            for size in sizes:
                for spp in spps:
                    case = {"scene": name, "triangles": ps.scene.triangle_count}
                    case |= run_case(renderer, ps, embree, size, spp, args.repeats)
                    cases.append(case)
                    print(
                        f"{name:14s} {case['size']:>9s} {spp:2d} spp",
                        f"izbshadow {case['izbshadow_ms']:8.1f} ms  Embree {case['embree_ms']:8.1f} ms",
                        f"ratio {case['embree_over_izbshadow']:5.2f}  agree {case['agreement'] * 100:.3f} %",
                        f"| rays {case['rays_ms']:8.1f} ms  ratio {case['rays_over_izbshadow']:5.2f}",
                        f"agree {case['rays_agreement'] * 100:.3f} %",
                        flush=True,
                    )
            embree.close()
    payload = make_payload(
        "cpu_frames", argv, device, repeats=args.repeats, embree_threads=threads, cases=cases
    )
    return publish("cpu_frames", payload, args.no_docs, docs=docs_section)


if __name__ == "__main__":
    raise SystemExit(main())
