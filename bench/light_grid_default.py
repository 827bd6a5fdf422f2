"""The default light grid (``light_resolution=None``) against a fixed 2048² grid, below 1080p.

The default keeps 1080p's light texels per pixel on smaller images (2048² at 1920x1080 and
above; izbshadow.settings.auto_light_resolution). For each size and scene, at 1 spp and 32 spp:
the frame time with the default grid and with 2048² (medians of interleaved frames, so both
see the same machine), their ratio, and each one's agreement with Embree shadow rays from the
very sample points. Writes bench/results/light_grid_default.json and the "light_grid_default"
section of docs/benchmarks.md.

    python bench/light_grid_default.py
    python bench/light_grid_default.py --sizes 160x120 --scenes wires --repeats 1 --no-docs
"""

from __future__ import annotations

import sys
from pathlib import Path
from statistics import median

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import (
    bench_parser,
    device_line,
    make_payload,
    markdown_table,
    measure_interleaved,
    publish,
    republish,
    sweep,
    update_docs_section,
)

import izbshadow as izb
from izbshadow import reference, scenes

FIXED = 2048
SCENES = ["wires", "grass", "sunset_city", "terrain", "ground_sphere", "hairball"]


def compare(renderer: izb.ShadowRenderer, ps: scenes.ProceduralScene, spp: int, repeats: int) -> dict:
    """Interleaved frames with the default grid and the fixed one: times and agreement."""
    # The fixed grid as given: without the texels-per-pixel cap that would widen it at 32 spp.
    # The grids alone differ: both with the paper's 4 cascades and the raster walk.
    paper = izb.Settings(spp=spp, cascades=4, light_walk="raster")
    fixed = paper.replace(light_resolution=FIXED, texels_per_pixel=None)
    grids = {"default": paper, "fixed": fixed}
    times, last = measure_interleaved(renderer, ps, grids, repeats)
    row = {"spp": spp, "grid": last["default"].settings.light_resolution}
    for key, res in last.items():
        truth = reference.visibility(ps.scene, res, ps.light, spp)
        row[f"{key}_ms"] = median(times[key])
        row[f"{key}_agreement"] = reference.agreement(res.visibility, truth, res.valid, spp)
        row[f"{key}_overflow"] = res.counters["overflow"]
    row["ratio"] = median(d / f for d, f in zip(times["default"], times["fixed"], strict=True))
    return row


def write_docs(payload: dict) -> None:
    rows = payload["rows"]

    def pct(v: float) -> str:
        return f"{v * 100:.3f} %"

    table = markdown_table(
        [
            *("size", "scene", "spp", "default grid", f"{FIXED}² ms", "default ms", "ratio"),
            *(f"agree {FIXED}²", "agree default"),
        ],
        [
            [
                r["size"],
                r["scene"],
                r["spp"],
                f"{r['grid']}²",
                f"{r['fixed_ms']:,.0f}",
                f"{r['default_ms']:,.0f}",
                f"{r['ratio']:.2f}×",
                pct(r["fixed_agreement"]),
                pct(r["default_agreement"]),
            ]
            for r in rows
        ],
    )
    update_docs_section(
        "light_grid_default",
        (
            "## The default light grid below 1080p\n\n"
            f"{device_line(payload['device'])}\nCommand: `{payload['command']}`. Frame `total` with "
            f"the default grid (`light_resolution=None`) and with {FIXED}², medians of "
            f"{payload['repeats']} interleaved frames each; ratio = default ÷ {FIXED}² (median of "
            "the pairs). Agreement: valid (pixel, sample) pairs matching Embree shadow rays from the "
            "same sample points.\n\n"
            f"{table}\n"
        ),
    )


def main(argv: list[str] | None = None) -> int:
    parser = bench_parser(__doc__, size=None, scenes=SCENES, repeats=3, quick=("--sizes", "160x90"))
    parser.add_argument("--sizes", default="320x240,640x480,1280x720", help="comma-separated WxH")
    parser.add_argument("--spps", default="1,32", help="comma-separated samples per pixel")
    args = parser.parse_args(argv)
    if args.docs_only:
        return republish("light_grid_default", None, write_docs)

    def line(row: dict) -> str:
        return (
            f"{row['size']:>9s} {row['scene']:13s} {row['spp']:2d} spp grid {row['grid']:4d}: "
            f"{row['ratio']:.2f}x, agree {row['fixed_agreement'] * 100:.3f} -> "
            f"{row['default_agreement'] * 100:.3f} %"
        )

    rows, device = sweep(
        args.sizes, args.scenes, args.spps, lambda r, ps, spp: compare(r, ps, spp, args.repeats), line
    )
    payload = make_payload("light_grid_default", argv, device, repeats=args.repeats, rows=rows)
    return publish("light_grid_default", payload, args.no_docs, None, write_docs)


if __name__ == "__main__":
    raise SystemExit(main())
