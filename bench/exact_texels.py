"""Which texels exact insertion lists a pixel in (Settings.exact_texels): every texel its
footprint quad touches, or only those that hold one of its samples.

Two tables, in one run, 32 spp, exact insertion:

* **scenes**: each scene at --size, default settings otherwise, the frames of both rules
  interleaved: nodes, visibility tests, longest list, build, light-walk and frame time, and
  whether the masks are bit for bit the same, with the lookup table (the default mask test) and
  with ``mask_test="exact"`` (where they are, but for the far samples of footprints seen nearly
  edge-on, whose shadows only the samples' texels find).
* **grids**: the sunset city (from above, one frustum) over light grids from 1024² to 4096²:
  the longest list and the nodes of both rules, to show how each shortens on finer grids.

Writes bench/results/exact_texels.json and the "exact_texels" section of docs/benchmarks.md.

    python bench/exact_texels.py
    python bench/exact_texels.py --size 640x360 --scenes wires --grids 1024 --repeats 1 --no-docs
"""

from __future__ import annotations

import sys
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
    measure_interleaved,
    median,
    parse_size,
    publish,
    republish,
    scene_from_spec,
    update_docs_section,
)

SCENES = ["ground_sphere", "wires", "hairball", "grass", "sunset_city", "sunset_city:view=ground", "terrain"]
RULES = ("footprint", "samples")


def exact(**change: Any) -> Any:
    import izbshadow as izb

    return izb.Settings(spp=32, insertion="exact", **change)


def scene_rows(r: Any, specs: list[str], repeats: int) -> list[dict]:
    rows = []
    for spec in specs:
        ps = scene_from_spec(spec)
        times, last = measure_interleaved(r, ps, {rule: exact(exact_texels=rule) for rule in RULES}, repeats)
        exact_masks = [
            r.render(ps.scene, ps.camera, ps.light, exact(exact_texels=rule, mask_test="exact")).visibility
            for rule in RULES
        ]
        quad, by_samples = last["footprint"], last["samples"]
        changed = np.unpackbits((quad.visibility ^ by_samples.visibility).view(np.uint8)).sum()
        row = {
            "scene": spec,
            "valid_samples": int(quad.counters["valid_pixels"]) * 32,
            "nodes": [quad.counters["izb_nodes"], by_samples.counters["izb_nodes"]],
            "tests": [quad.counters["visibility_tests"], by_samples.counters["visibility_tests"]],
            "longest": [quad.counters["max_list_length"], by_samples.counters["max_list_length"]],
            "build_ms": [quad.timings_ms["build_izb"], by_samples.timings_ms["build_izb"]],
            "walk_ms": [
                quad.timings_ms.get("light_raster", 0.0) + quad.timings_ms.get("zcull", 0.0),
                by_samples.timings_ms.get("light_raster", 0.0) + by_samples.timings_ms.get("zcull", 0.0),
            ],
            "frame_ms": [median(times["footprint"]), median(times["samples"])],
            "table_bits_changed": int(changed),
            "same_mask_exact_test": bool(np.array_equal(*exact_masks)),
        }
        row["ratio"] = row["frame_ms"][1] / row["frame_ms"][0]
        rows.append(row)
        print(
            f"{spec:>24}: nodes {row['nodes'][0]:,} -> {row['nodes'][1]:,}, tests {row['tests'][0]:,} -> "
            f"{row['tests'][1]:,}, longest {row['longest'][0]} -> {row['longest'][1]}, build "
            f"{row['build_ms'][0]:.0f} -> {row['build_ms'][1]:.0f} ms, frame {row['frame_ms'][0]:.0f} -> "
            f"{row['frame_ms'][1]:.0f} ms ({row['ratio']:.2f}x), table bits changed {changed}, "
            f"same mask (exact test) {row['same_mask_exact_test']}",
            flush=True,
        )
    return rows


def grid_rows(r: Any, grids: list[int]) -> list[dict]:
    from izbshadow import scenes

    ps = scenes.get("sunset_city")
    rows = []
    for side in grids:
        found = {
            rule: r.render(
                ps.scene, ps.camera, ps.light, exact(exact_texels=rule, cascades=1, light_resolution=side)
            )
            for rule in RULES
        }
        row = {
            "grid": side,
            "longest": [found[rule].counters["max_list_length"] for rule in RULES],
            "nodes": [found[rule].counters["izb_nodes"] for rule in RULES],
        }
        rows.append(row)
        print(f"sunset_city, one frustum, {side}²: longest {row['longest']}, nodes {row['nodes']}")
    return rows


def write_docs(payload: dict[str, Any]) -> None:
    rows = payload["rows"]
    width, height = payload["size"]
    table = [
        [
            r["scene"],
            f"{r['nodes'][0]:,} → {r['nodes'][1]:,}",
            f"{r['tests'][0]:,} → {r['tests'][1]:,}",
            f"{r['longest'][0]} → {r['longest'][1]}",
            f"{r['build_ms'][0]:.0f} → {r['build_ms'][1]:.0f}",
            f"{r['walk_ms'][0]:.0f} → {r['walk_ms'][1]:.0f}",
            f"{r['frame_ms'][0]:.0f} → {r['frame_ms'][1]:.0f}",
            f"{r['ratio']:.2f}",
            f"{r['table_bits_changed']:,} of {r['valid_samples']:,}",
            "yes" if r["same_mask_exact_test"] else "**no**",
        ]
        for r in rows
    ]
    grids = [
        [f"{g['grid']}²", f"{g['longest'][0]} → {g['longest'][1]}", f"{g['nodes'][0]:,} → {g['nodes'][1]:,}"]
        for g in payload["grid_rows"]
    ]
    ratios = [r["ratio"] for r in rows]
    body = (
        f"## Exact insertion: the samples' texels, {width}×{height}\n\n"
        f"{payload['device_line']}\n\n`{payload['command']}`\n\n"
        '32 spp, `insertion="exact"`; `exact_texels="footprint"` (the default) → `"samples"`, '
        "frames interleaved, median of the repeats. Walk = z-cull and light raster. Mask bits "
        "that differ with the lookup table, and whether the masks are the same with "
        '`mask_test="exact"`:\n\n'
        + markdown_table(
            [
                "scene",
                "nodes",
                "tests",
                "longest list",
                "build ms",
                "walk ms",
                "frame ms",
                "samples ÷ footprint",
                "table bits changed",
                "same mask (exact test)",
            ],
            table,
        )
        + f"\n\nFrame samples ÷ footprint: {min(ratios):.2f}–{max(ratios):.2f}"
        f" (median {median(ratios):.2f}).\n\n"
        "On llvmpipe the build's sample placement (the count stage's; the insert stage reuses its "
        "windows) about evens out with the shorter walk at the default grids, so the quad's texels "
        "stay the default; the samples' pay on grids finer than the footprints (hot spots: "
        "bench/cascades.py).\n\n"
        "The sunset city from above, one frustum, by light grid (footprint → samples):\n\n"
        + markdown_table(["grid", "longest list", "nodes"], grids)
        + "\n"
    )
    update_docs_section("exact_texels", body)


def main(argv: list[str] | None = None) -> int:
    parser = bench_parser(__doc__ or "", size="1920x1080", scenes=SCENES, repeats=2, quick=("--grids", "256"))
    parser.add_argument("--grids", default="1024,2048,4096", help="comma-separated light grid sides")
    args = parser.parse_args(argv)
    if args.docs_only:
        return republish("exact_texels", None, write_docs)
    import izbshadow as izb

    width, height = parse_size(args.size)
    with izb.ShadowRenderer(width=width, height=height) as r:
        rows = scene_rows(r, args.scenes.split(","), args.repeats)
        grids = grid_rows(r, [int(g) for g in args.grids.split(",")])
        device = device_summary(dict(r.device_info))
    payload = make_payload(
        "exact_texels",
        argv,
        device,
        size=[width, height],
        rows=rows,
        grid_rows=grids,
        device_line=device_line(device),
    )
    return publish("exact_texels", payload, args.no_docs, docs=write_docs)


if __name__ == "__main__":
    raise SystemExit(main())
