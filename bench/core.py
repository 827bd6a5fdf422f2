"""Core benchmark (issue: core): IZB 1 spp against shadow maps and Embree at 1920x1080.

For each procedural scene (default size, plus hairball and terrain at >= 1M triangles), in
one run: the IZB frame time, shadow maps at 2048^2 and 8192^2 over the same light frustum,
Embree casting one shadow ray per valid pixel (with and without its BVH build), and each
method's agreement with Embree. Writes bench/results/core.json and the "core" section of
docs/benchmarks.md.

    python bench/core.py                       # the full run
    python bench/core.py --size 640x360 --scenes wires,grass --repeats 2   # a quick look
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np
from _common import (
    PASSES,
    bench_parser,
    device_summary,
    make_payload,
    markdown_table,
    median,
    publish,
    republish,
    timed,
    update_docs_section,
)

import izbshadow as izb
from izbshadow import reference, scenes

DEFAULT_CASES = [
    ("ground_sphere", {}),
    ("wires", {}),
    ("hairball", {}),
    ("grass", {}),
    ("sunset_city", {}),
    ("terrain", {}),
    ("hairball", {"triangles": 1_000_000}),
    ("terrain", {"triangles": 1_000_000}),
]


def embree_times(ps: scenes.ProceduralScene, res: izb.RenderResult, repeats: int):
    """Embree, one shadow ray per valid pixel: (BVH build ms, trace ms list, mask).

    The rays (the IZB's own origins and directions) are prepared once, untimed, so the trace
    time is Embree's occlusion query alone.
    """
    build_ms, bvh = [], None
    for _ in range(repeats):
        bvh = reference.EmbreeScene(ps.scene)
        build_ms.append(bvh.build_seconds * 1e3)
    origins = reference.ray_origins(res)
    directions, tfar = reference.shadow_rays(res, ps.light, origins)
    cast = res.valid & np.isfinite(origins).all(axis=-1)
    o, d, t = origins[cast], directions[cast], tfar[cast]
    trace, hit = timed(lambda: bvh.occluded(o, d, t), repeats)
    mask = np.ones(res.valid.shape, np.uint32)
    mask[cast] = np.where(hit, 0, 1)
    return median(build_ms), trace, mask


def run_case(
    r: izb.ShadowRenderer, name: str, params: dict, repeats: int, light_res: int, cascades: int
) -> dict:
    ps = scenes.get(name, **params)
    izb_settings = izb.Settings(light_resolution=light_res, cascades=cascades)
    r.render(ps.scene, ps.camera, ps.light, izb_settings)  # compile + upload, untimed
    frames = [r.render(ps.scene, ps.camera, ps.light, izb_settings) for _ in range(repeats)]
    res = frames[-1]
    izb_total = median([f.timings_ms["total"] for f in frames])
    passes = {k: median([f.timings_ms[k] for f in frames]) for k in res.timings_ms}
    build_ms, trace_ms, truth = embree_times(ps, res, repeats)
    row = {
        "scene": name,
        "triangles": ps.scene.triangle_count,
        "izb_ms": izb_total,
        "izb_passes_ms": passes,
        "izb_agreement": reference.agreement(res.visibility, truth, res.valid),
        "counters": res.counters,
        "table1": res.table1,
        "embree_build_ms": build_ms,
        "embree_trace_ms": median(trace_ms),
        "embree_rays": int(res.valid.sum()),
    }
    row["embree_total_ms"] = row["embree_build_ms"] + row["embree_trace_ms"]
    for sm_res in (2048, 8192):
        sm_settings = izb.Settings(
            method="shadow_map", light_resolution=light_res, shadow_map_resolution=sm_res, pcf=1
        )
        r.render(ps.scene, ps.camera, ps.light, sm_settings)
        sm_frames = [r.render(ps.scene, ps.camera, ps.light, sm_settings) for _ in range(repeats)]
        sm = sm_frames[-1]
        row[f"sm{sm_res}_ms"] = median([f.timings_ms["total"] for f in sm_frames])
        row[f"sm{sm_res}_agreement"] = reference.agreement(sm.visibility, truth, sm.valid)
    row["izb_vs_embree_total"] = row["embree_total_ms"] / row["izb_ms"]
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
            "IZB ms",
            "IZB agree %",
            "SM 2048² ms",
            "SM 2048² agree %",
            "SM 8192² ms",
            "SM 8192² agree %",
            "Embree build ms",
            "Embree trace ms",
            "(Embree build + trace) ÷ IZB",
            "Embree trace ÷ IZB",
            "tests / px",
        ],
        [
            [
                r["scene"],
                r["triangles"],
                r["izb_ms"],
                pct(r["izb_agreement"]),
                r["sm2048_ms"],
                pct(r["sm2048_agreement"]),
                r["sm8192_ms"],
                pct(r["sm8192_agreement"]),
                r["embree_build_ms"],
                r["embree_trace_ms"],
                r["embree_total_ms"] / r["izb_ms"],
                r["embree_trace_ms"] / r["izb_ms"],
                r["table1"]["tests_per_pixel"],
            ]
            for r in rows
        ],
    )
    pass_names = [p for p in PASSES if p in rows[0]["izb_passes_ms"]]  # pipeline order
    passes = markdown_table(
        ["scene", "triangles", *pass_names, "readback"],
        [
            [
                r["scene"],
                r["triangles"],
                *[r["izb_passes_ms"][k] for k in pass_names],
                r["izb_passes_ms"]["readback"],
            ]
            for r in rows
        ],
    )
    work = markdown_table(
        [
            "scene",
            "triangles",
            "light-space fragments",
            "visibility tests",
            "tests / fragment",
            "tests / pixel",
            "max list length",
        ],
        [
            [
                r["scene"],
                r["triangles"],
                r["table1"]["light_fragments"],
                r["table1"]["visibility_tests"],
                r["table1"]["tests_per_fragment"],
                r["table1"]["tests_per_pixel"],
                r["counters"]["max_list_length"],
            ]
            for r in rows
        ],
    )
    body = (
        f"## Core: IZB 1 spp vs shadow maps vs Embree ({width}×{height})\n\n"
        f"Device: {device['renderer']} ({device['gl_version']}, {device['backend']}) on "
        f"{device['cpu']} × {device['cpu_count']}; commit {device['commit']}.\n"
        f"Command: `{payload['command']}`. Median of {payload['repeats']} frames per method. IZB and "
        "shadow-map times are the GPU passes (wall clock after `ctx.finish()` on llvmpipe), "
        "without readback. Embree casts one shadow ray per valid pixel from the very origins the "
        "IZB tests (`izbshadow.reference`), on the same 2 CPU cores that run llvmpipe; its trace "
        "time is the occlusion query alone (rays prepared beforehand). Agreement is the fraction "
        f"of valid pixels whose bit matches Embree's. Light grid {payload['light_resolution']}², "
        f"{payload.get('cascades', 4)} light frustum(s) (`bench/ablation.py` measures cascades).\n\n"
        f"{table}\n\nIZB per-pass medians (ms; `readback` is not in the IZB total):\n\n{passes}\n\n"
        f"Work counters (the paper's Table 1 columns):\n\n{work}\n"
    )
    update_docs_section("core", body)


def main(argv: list[str] | None = None) -> int:
    parser = bench_parser(__doc__, scenes=None, quick=("--scenes", "wires"))
    parser.add_argument("--scenes", default=None, help="comma-separated names (default: the full suite)")
    parser.add_argument("--light-resolution", type=int, default=2048)
    parser.add_argument(
        "--cascades",
        type=int,
        default=1,
        help="light frusta (default 1: the single-frustum pipeline this benchmark measures)",
    )
    args = parser.parse_args(argv)
    if args.docs_only:
        return republish("core", None, write_docs)
    width, height = (int(v) for v in args.size.lower().split("x"))
    cases = DEFAULT_CASES if args.scenes is None else [(n, {}) for n in args.scenes.split(",")]

    rows = []
    with izb.ShadowRenderer(width, height) as r:
        device = device_summary(r.device_info)
        for name, params in cases:
            row = run_case(r, name, params, args.repeats, args.light_resolution, args.cascades)
            rows.append(row)
            print(
                f"{name:13s} {row['triangles']:>9,} tris  IZB {row['izb_ms']:7.1f} ms "
                f"(agree {row['izb_agreement'] * 100:.3f} %)  SM2048 {row['sm2048_ms']:6.1f} ms "
                f"({row['sm2048_agreement'] * 100:.2f} %)  SM8192 {row['sm8192_ms']:6.1f} ms "
                f"({row['sm8192_agreement'] * 100:.2f} %)  Embree {row['embree_build_ms']:.0f}+"
                f"{row['embree_trace_ms']:.0f} ms",
                flush=True,
            )

    payload = make_payload(
        "core",
        argv,
        device,
        size=[width, height],
        light_resolution=args.light_resolution,
        cascades=args.cascades,
        repeats=args.repeats,
        rows=rows,
    )
    return publish("core", payload, args.no_docs, None, write_docs)


if __name__ == "__main__":
    raise SystemExit(main())
