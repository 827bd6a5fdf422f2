"""32 samples per pixel at 1920x1080: cost against 1 spp and Embree, approximate vs exact.

For each procedural scene, in one run: the 1-spp and 32-spp (approximate and exact insertion)
frame times, the 32 spp / 1 spp ratio (goal <= 2.0; the paper measured 2.1-3.5), each 32-spp
mode's agreement with and leak against Embree casting 32 rays per pixel from the very same
sample points, and Embree's own time for those rays (goal: IZB >= 10x faster). Writes
bench/results/spp32.json and the "spp32" section of docs/benchmarks.md.

    python bench/spp32.py
    python bench/spp32.py --size 640x360 --scenes wires --repeats 1 --no-docs     # quick look
"""

from __future__ import annotations

import sys
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np
from _common import (
    bench_parser,
    device_summary,
    make_payload,
    markdown_table,
    median,
    publish,
    republish,
    scene_from_spec,
    update_docs_section,
)

import izbshadow as izb
from izbshadow import reference
from izbshadow.errors import IzbOverflowWarning

# A scene name, or name:key=value (bench/_common.scene_from_spec): the city from the ground too.
SCENES = ["ground_sphere", "wires", "hairball", "grass", "sunset_city", "sunset_city:view=ground", "terrain"]


def frame_ms(r: izb.ShadowRenderer, ps, settings: izb.Settings, repeats: int):
    """Median GPU-pass milliseconds over ``repeats`` frames (after one untimed frame)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IzbOverflowWarning)
        r.render(ps.scene, ps.camera, ps.light, settings)
        frames = [r.render(ps.scene, ps.camera, ps.light, settings) for _ in range(repeats)]
    return median([f.timings_ms["total"] for f in frames]), frames[-1]


def embree_32(ps, res: izb.RenderResult) -> tuple[float, float, np.ndarray]:
    """Embree, 32 rays per valid pixel from the IZB's sample points: (build ms, trace ms, mask).

    Rays are generated row-chunk by row-chunk, untimed; only the occlusion queries are timed.
    """
    bvh = reference.EmbreeScene(ps.scene)
    pattern = res.settings.pattern
    valid = res.valid
    height, width = valid.shape
    mask = np.full(valid.shape, 0xFFFFFFFF, np.uint32)
    bits = np.uint32(1) << np.arange(32, dtype=np.uint32)
    trace = 0.0
    rows_per_chunk = max(1, (1 << 20) // (width * 32))
    for top in range(0, height, rows_per_chunk):
        rows = slice(top, min(height, top + rows_per_chunk))
        if not valid[rows].any():
            continue
        origins = reference.sample_origins(res, pattern, rows)
        dirs, tfar = reference.shadow_rays(res, ps.light, origins)
        cast = valid[rows][..., None] & np.isfinite(origins).all(-1)
        o, d, t = origins[cast], dirs[cast], tfar[cast]
        start = time.perf_counter()
        hit = bvh.occluded(o, d, t)
        trace += time.perf_counter() - start
        occ = np.zeros(cast.shape, bool)
        occ[cast] = hit
        lit = np.bitwise_or.reduce(np.where(occ, np.uint32(0), bits), axis=-1)
        mask[rows] = np.where(valid[rows], lit, mask[rows])
    return bvh.build_seconds * 1e3, trace * 1e3, mask


def coarse(row: dict) -> str:
    """Approximate insertion's footprints wider than the raster's dilation covers, % of pixels."""
    counters = row.get("approx_counters", {})
    if "coarse_footprints" not in counters:
        return "—"
    return pct(counters["coarse_footprints"] / max(counters.get("valid_pixels", 0), 1))


def run_scene(r: izb.ShadowRenderer, name: str, repeats: int, light_res: int, cascades: int) -> dict:
    ps = scene_from_spec(name)
    one_ms, _ = frame_ms(r, ps, izb.Settings(spp=1, light_resolution=light_res, cascades=cascades), repeats)
    approx_ms, approx = frame_ms(
        r, ps, izb.Settings(spp=32, light_resolution=light_res, cascades=cascades), repeats
    )
    exact_ms, exact = frame_ms(
        r, ps, izb.Settings(spp=32, insertion="exact", light_resolution=light_res, cascades=cascades), repeats
    )
    build_ms, trace_ms, truth = embree_32(ps, approx)
    row = {
        "scene": name,
        "triangles": ps.scene.triangle_count,
        "spp1_ms": one_ms,
        "approx_ms": approx_ms,
        "exact_ms": exact_ms,
        "embree32_build_ms": build_ms,
        "embree32_trace_ms": trace_ms,
    }
    for label, res in (("approx", approx), ("exact", exact)):
        rep = reference.mismatch_report(res.visibility, truth, res.valid, spp=32)
        samples = max(rep["valid_pixels"] * 32, 1)
        row[f"{label}_agreement"] = 1 - rep["rate"]
        row[f"{label}_leak"] = rep["leaks"] / samples
        row[f"{label}_nodes_per_pixel"] = res.counters["izb_nodes"] / max(res.counters["valid_pixels"], 1)
        row[f"{label}_overflow"] = res.counters["overflow"]
        row[f"{label}_counters"] = res.counters
        row[f"{label}_passes_ms"] = res.timings_ms
    row["ratio_32_over_1"] = approx_ms / one_ms
    row["embree_over_izb32"] = (build_ms + trace_ms) / approx_ms
    return row


def pct(x: float) -> str:
    return f"{x * 100:.3f}"


def write_docs(payload: dict) -> None:
    rows, device = payload["rows"], payload["device"]
    width, height = payload["size"]
    table = markdown_table(
        [
            "scene",
            "triangles",
            "1 spp ms",
            "32 spp ms (approx.)",
            "32 ÷ 1",
            "32 spp exact ms",
            "approx. agree %",
            "approx. leak %",
            "approx. coarse footprints %",
            "exact agree %",
            "exact leak %",
            "exact overflow",
            "nodes / px (approx., exact)",
            "Embree 32 rays ms (build + trace)",
            "Embree ÷ IZB 32",
        ],
        [
            [
                r["scene"],
                r["triangles"],
                r["spp1_ms"],
                r["approx_ms"],
                r["ratio_32_over_1"],
                r["exact_ms"],
                pct(r["approx_agreement"]),
                pct(r["approx_leak"]),
                coarse(r),
                pct(r["exact_agreement"]),
                pct(r["exact_leak"]),
                r["exact_overflow"],
                f"{r['approx_nodes_per_pixel']:.2f}, {r['exact_nodes_per_pixel']:.2f}",
                f"{r['embree32_build_ms']:,.0f} + {r['embree32_trace_ms']:,.0f}",
                r["embree_over_izb32"],
            ]
            for r in rows
        ],
    )
    ratios = [r["ratio_32_over_1"] for r in rows]
    body = (
        f"## 32 samples per pixel ({width}×{height})\n\n"
        f"Device: {device['renderer']} ({device['gl_version']}, {device['backend']}) on "
        f"{device['cpu']} × {device['cpu_count']}; commit {device['commit']}.\n"
        f"Command: `{payload['command']}`. Median of {payload['repeats']} frames; GPU passes only. "
        f"Light grid {payload['light_resolution']}², {payload.get('cascades', 4)} light frustum(s), "
        "edge-mask table 1024×1024. Agreement and leak "
        "are over the samples of valid pixels, against Embree casting 32 rays per pixel from the "
        "same sample points (leak = lit by the IZB, shadowed by Embree). Embree's trace time is "
        "its occlusion queries alone. *Coarse footprints*: approximate insertion's pixel "
        "footprints that need more nodes than their budget to be covered, a node for every "
        "2 × dilation texels each way (`counters['coarse_footprints']`, per frustum), as % of "
        "valid pixels. 32 ÷ 1 ranges "
        f"{min(ratios):.2f}–{max(ratios):.2f} (mean {np.mean(ratios):.2f}).\n\n{table}\n"
    )
    update_docs_section("spp32", body)


def main(argv: list[str] | None = None) -> int:
    parser = bench_parser(__doc__, scenes=None, quick=("--scenes", "wires"))
    parser.add_argument("--scenes", default=",".join(SCENES))
    parser.add_argument("--light-resolution", type=int, default=2048)
    parser.add_argument(
        "--cascades",
        type=int,
        default=1,
        help="light frusta (default 1: the single-frustum pipeline this benchmark measures)",
    )
    args = parser.parse_args(argv)
    if args.docs_only:
        return republish("spp32", None, write_docs)
    width, height = (int(v) for v in args.size.lower().split("x"))
    rows = []
    with izb.ShadowRenderer(width, height) as r:
        device = device_summary(r.device_info)
        for name in args.scenes.split(","):
            row = run_scene(r, name, args.repeats, args.light_resolution, args.cascades)
            rows.append(row)
            print(
                f"{name:13s} 1spp {row['spp1_ms']:7.1f}  32spp {row['approx_ms']:7.1f} "
                f"({row['ratio_32_over_1']:.2f}x)  exact {row['exact_ms']:7.1f}  "
                f"agree {row['approx_agreement'] * 100:.3f}/{row['exact_agreement'] * 100:.3f} %  "
                f"leak {row['approx_leak'] * 100:.3f}/{row['exact_leak'] * 100:.3f} %  "
                f"Embree32 {row['embree32_build_ms'] + row['embree32_trace_ms']:.0f} ms "
                f"({row['embree_over_izb32']:.1f}x)",
                flush=True,
            )
    payload = make_payload(
        "spp32",
        argv,
        device,
        size=[width, height],
        light_resolution=args.light_resolution,
        cascades=args.cascades,
        repeats=args.repeats,
        rows=rows,
    )
    return publish("spp32", payload, args.no_docs, None, write_docs)


if __name__ == "__main__":
    raise SystemExit(main())
