"""Whole frames on a CPU: izbshadow against the ray-traced pipeline a skilled user would write.

For each scene, size and spp, in one run on one machine: the median wall time of a whole
izbshadow frame (``ShadowRenderer.render``, readback included), and of an Embree pipeline over
a BVH built once per scene (not timed): primary rays through the pixel centres, then occlusion
rays towards the light from the valid hits only (1 spp: one per pixel; 8-32 spp: one per
sample, from the tangent-plane sample points of shared/DESIGN.md, section 4, with the IZB's
sample pattern and ray offset). Also how often the two agree on pixels where both see the
same surface. Writes bench/results/cpu_frames.json and the "cpu_frames" section of
docs/benchmarks.md.

embreex casts rays on one thread; llvmpipe uses every core. Benchmark on a quiet machine.

    python bench/cpu_frames.py
    python bench/cpu_frames.py --sizes 320x240 --spps 1 --scenes wires --repeats 2 --no-docs
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from types import SimpleNamespace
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


def load_scene(name: str) -> Any:
    if name != "own":
        return scenes.get(name)
    folder = shared_scenes_dir()
    if folder is None or not (folder / OWN_MESH).exists():
        raise SystemExit(f"the 'own' scene needs ../shared/scenes/{OWN_MESH}; leave it out of --scenes")
    return from_mesh_file(folder / OWN_MESH)


class EmbreePipeline:
    """Primary rays, then shadow rays from the hits, over one BVH built for the scene."""

    def __init__(self, scene: izb.Scene) -> None:
        self.scene = scene
        self.bvh = reference.EmbreeScene(scene)

    def frame(
        self, camera: izb.Camera, light: izb.DirectionalLight, settings: izb.Settings, size: tuple[int, int]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(H, W) uint32 visibility masks like RenderResult.visibility (bit i = sample i lit), the
        (H, W, 3) scene-local surface points seen, and the (H, W) valid pixels."""
        width, height = size
        origin = self.scene.origin
        near, far = 0.1, 1000.0  # only the ray directions matter
        proj = camera.projection(width / height, near, far)
        base, dx, dy = pixel_ray_steps(camera.view, proj, width, height)
        eye = camera.eye - origin
        ys, xs = np.mgrid[0:height, 0:width]
        dirs = base + (xs[..., None] + 0.5) * dx + (ys[..., None] + 0.5) * dy
        eyes = np.broadcast_to(eye, dirs.shape).reshape(-1, 3)
        t, _, normal = self.bvh.intersect(eyes, dirs.reshape(-1, 3))
        hit = np.isfinite(t).reshape(height, width)
        position = np.full((height, width, 3), np.nan)
        position[hit] = (eye + dirs.reshape(-1, 3) * t[:, None]).reshape(height, width, 3)[hit]
        normal = normal.reshape(height, width, 3)
        length = np.linalg.norm(normal, axis=-1, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            normal = normal / length
        # Geometric normals facing the camera, as the G-buffer stores them.
        facing = np.einsum("hwc,hwc->hw", normal, eye - np.nan_to_num(position))
        normal = np.where((facing < 0)[..., None], -normal, normal)
        normal[~hit] = np.nan
        to_light = -np.asarray(light.direction, np.float64)
        valid = hit & (np.einsum("hwc,c->hw", np.nan_to_num(normal), to_light) > 0)
        # The reference's sample definitions read these fields of a result.
        seen = SimpleNamespace(
            position_local=position,
            normal=normal,
            view=camera.view,
            proj=proj,
            origin=origin,
            valid=valid,
            settings=settings,
        )
        return reference.visibility(self.scene, seen, light, embree=self.bvh), position, valid


def measure(fn: Any, repeats: int) -> tuple[float, Any]:
    """Median seconds of ``repeats`` calls after one untimed call, and the last result."""
    out = fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - start)
    return median(times), out


def run_case(
    renderer: izb.ShadowRenderer,
    ps: Any,
    embree: EmbreePipeline,
    size: tuple[int, int],
    spp: int,
    repeats: int,
) -> dict[str, Any]:
    renderer.resize(*size)
    settings = izb.Settings(spp=spp)
    izb_s, res = measure(lambda: renderer.render(ps.scene, ps.camera, ps.light, settings), repeats)
    resolved = res.settings
    ray_s, (mask, position, valid) = measure(
        lambda: embree.frame(ps.camera, ps.light, resolved, size), repeats
    )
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
        "timings_ms": res.timings_ms,
        "settings": {k: resolved.as_dict()[k] for k in ("cascades", "light_resolution", "light_walk")},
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
        ]
        for case in payload["cases"]
    ]
    table = markdown_table(
        ["scene", "triangles", "size", "spp", "izbshadow ms", "Embree ms", "Embree ÷ izbshadow", "agree"],
        rows,
    )
    body = (
        "### Whole frames on a CPU against an Embree pipeline (BVH reused)\n\n"
        f"{device_line(payload['device'])}; `{payload['command']}`. Median wall time per frame "
        "(izbshadow: `render()` with readback; Embree: primary rays, then occlusion rays from the "
        "valid hits, one per sample, on one thread). Ratio > 1: izbshadow is faster. Agreement: "
        "samples of the pixels where both see the same point of a surface facing the light.\n\n"
        + table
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
            for size in sizes:
                for spp in spps:
                    case = {"scene": name, "triangles": ps.scene.triangle_count}
                    case |= run_case(renderer, ps, embree, size, spp, args.repeats)
                    cases.append(case)
                    print(
                        f"{name:14s} {case['size']:>9s} {spp:2d} spp",
                        f"izbshadow {case['izbshadow_ms']:8.1f} ms  Embree {case['embree_ms']:8.1f} ms",
                        f"ratio {case['embree_over_izbshadow']:5.2f}  agree {case['agreement'] * 100:.3f} %",
                        flush=True,
                    )
    payload = make_payload("cpu_frames", argv, device, repeats=args.repeats, cases=cases)
    return publish("cpu_frames", payload, args.no_docs, docs=docs_section)


if __name__ == "__main__":
    raise SystemExit(main())
