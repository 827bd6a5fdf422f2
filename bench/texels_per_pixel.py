"""32-spp light grids widened to at most N texels per pixel (``Settings.texels_per_pixel``).

For each scene at 1920x1080, 32 spp, default settings (four cascades): frames with
``texels_per_pixel`` = None (every grid fits its samples) and each limit given, interleaved in
one run; frame time, its ratio to None, IZB nodes, the longest list, the footprints approximate
insertion cannot cover, and agreement with Embree shadow rays from the very sample points.
Writes bench/results/texels_per_pixel.json and the "texels_per_pixel" section of
docs/benchmarks.md.

    python bench/texels_per_pixel.py
    python bench/texels_per_pixel.py --size 320x180 --scenes wires --repeats 1 --no-docs
"""

from __future__ import annotations

import sys
from pathlib import Path
from statistics import median

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import (
    bench_parser,
    device_line,
    device_summary,
    make_payload,
    markdown_table,
    measure_interleaved,
    parse_size,
    publish,
    republish,
    scene_from_spec,
    update_docs_section,
)

import izbshadow as izb
from izbshadow import reference, scenes

SCENES = ["sunset_city", "sunset_city:view=ground", "terrain", "hairball"]


def compare(renderer: izb.ShadowRenderer, ps: scenes.ProceduralScene, limits: list, repeats: int) -> list:
    """Interleaved 32-spp frames for each limit: one row per limit."""
    settings = {k: izb.Settings(spp=32, texels_per_pixel=k) for k in limits}
    times, last = measure_interleaved(renderer, ps, settings, repeats)
    rows = []
    for k, res in last.items():
        truth = reference.visibility(ps.scene, res, ps.light, 32)
        c = res.counters
        rows.append(
            {
                "texels_per_pixel": k,
                "ms": median(times[k]),
                "ratio": median(t / b for t, b in zip(times[k], times[None], strict=True)),
                "nodes": c["izb_nodes"],
                "max_list": c["max_list_length"],
                "coarse": c["coarse_footprints"],
                "valid_pixels": c["valid_pixels"],
                "agreement": reference.agreement(res.visibility, truth, res.valid, 32),
            }
        )
    return rows


def write_docs(payload: dict) -> None:
    table = markdown_table(
        ["scene", "texels / pixel", "frame ms", "÷ None", "nodes", "longest list", "coarse %", "agree %"],
        [
            [
                r["scene"],
                "None" if r["texels_per_pixel"] is None else f"{r['texels_per_pixel']:g}",
                f"{r['ms']:,.0f}",
                f"{r['ratio']:.2f}",
                f"{r['nodes']:,}",
                r["max_list"],
                f"{r['coarse'] / max(r['valid_pixels'], 1) * 100:.2f}",
                f"{r['agreement'] * 100:.4f}",
            ]
            for r in payload["rows"]
        ],
    )
    width, height = payload["size"]
    update_docs_section(
        "texels_per_pixel",
        (
            f"## 32-spp grids capped in texels per pixel ({width}×{height})\n\n"
            f"{device_line(payload['device'])}\nCommand: `{payload['command']}`. 32 spp, default "
            "settings but `texels_per_pixel` (four cascades, 2048² each); frame `total`, median of "
            f"{payload['repeats']} interleaved frames; ÷ None: median ratio of the pairs to the "
            "frame whose grids all fit their samples. *Coarse*: footprints that need more nodes "
            "than their budget (`counters['coarse_footprints']`), as % of valid pixels. Agreement: "
            "(pixel, sample) pairs matching Embree shadow rays from the same sample points.\n\n"
            f"{table}\n"
        ),
    )


def main(argv: list[str] | None = None) -> int:
    parser = bench_parser(__doc__, scenes=SCENES, repeats=2, quick=("--limits", "4"))
    parser.add_argument("--limits", default="16,4", help="caps, comma-separated (None always runs)")
    args = parser.parse_args(argv)
    if args.docs_only:
        return republish("texels_per_pixel", None, write_docs)
    width, height = parse_size(args.size)
    limits = [None, *(float(v) for v in args.limits.split(","))]
    rows = []
    with izb.ShadowRenderer(width, height) as r:
        device = device_summary(r.device_info)
        for spec in args.scenes.split(","):
            for row in compare(r, scene_from_spec(spec), limits, args.repeats):
                rows.append({"scene": spec, **row})
                print(
                    f"{spec:24s} {row['texels_per_pixel']!s:>5s}: {row['ms']:7.0f} ms "
                    f"({row['ratio']:.2f}x) nodes {row['nodes']:>9,} longest {row['max_list']:>4} "
                    f"agree {row['agreement'] * 100:.4f} %",
                    flush=True,
                )
    payload = make_payload(
        "texels_per_pixel", argv, device, repeats=args.repeats, rows=rows, size=[width, height]
    )
    return publish("texels_per_pixel", payload, args.no_docs, None, write_docs)


if __name__ == "__main__":
    raise SystemExit(main())
