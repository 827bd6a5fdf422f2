"""Light-raster time against the light grid's resolution, 256² to 4096² (the paper's Figure 9).

Scenes terrain and sunset_city at 1920x1080, 1 spp and 32 spp, 4 cascades where the grids fit
this device's storage blocks (one cascade beyond, flagged). The paper found 1-spp time flat
across 1400²-2500² and 32 spp slower at high resolutions. Writes
bench/results/sweep_light_resolution.json, .png and the docs section.

    python bench/sweep_light_resolution.py
    python bench/sweep_light_resolution.py --size 320x180 --resolutions 256,512 --scenes wires --no-docs
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import (
    bench_parser,
    device_line,
    device_summary,
    make_payload,
    markdown_table,
    measure,
    parse_size,
    publish,
    pyplot,
    republish,
    save_figure,
    update_docs_section,
)

import izbshadow as izb
from izbshadow import scenes
from izbshadow.errors import IzbLimitError
from izbshadow.pipeline.layout import grid_texels

RESOLUTIONS = "256,512,1024,1400,2048,2500,4096"


PARSER = {  # bench_parser options
    "quick": ("--size", "320x180", "--resolutions", "256,512", "--scenes", "wires"),
}


def settings_for(r: izb.ShadowRenderer, spp: int, res: int, light) -> izb.Settings:
    """The raster walk, with 4 cascades when the grids fit the storage-block limit, else 1; grids as given (no
    ``texels_per_pixel`` cap, which would widen the finest ones at 32 spp)."""
    limit = r.device_info["limits"]["max_ssbo_block_size"]
    cascades = 4 if 4 * grid_texels(res) * 4 <= limit else 1
    return izb.Settings(
        spp=spp, light_resolution=res, cascades=cascades, light_walk="raster", texels_per_pixel=None
    )


def _spread(rows: list[dict], key: str) -> str:
    """max ÷ min − 1 of ``key`` over ``rows``, as a percentage."""
    values = [r[key] for r in rows if key in r]
    return f"{(max(values) / min(values) - 1) * 100:.0f} %" if len(values) > 1 else "—"


def _about_default(rows: list[dict], key: str) -> str:
    """Least and most ``key`` over ``rows`` against the 2048² default's, as percentages."""
    default = next((r[key] for r in rows if r["resolution"] == 2048 and key in r), None)
    values = [r[key] for r in rows if key in r]
    if default is None or len(values) < 2:
        return "—"
    low, high = (min(values) / default - 1) * 100, (max(values) / default - 1) * 100
    return f"{low:+.0f} % … {high:+.0f} %".replace("-", "−")


def write_docs(payload: dict) -> None:
    rows = payload["rows"]
    resolutions = payload["resolutions"]
    table_rows, notes = [], []
    for name in payload["scenes"]:
        for spp in (1, 32):
            sel = {r["resolution"]: r for r in rows if r["scene"] == name and r["spp"] == spp}
            cells = [
                f"{sel[q]['raster_ms']:,.0f}"
                + ("¹" if sel[q]["cascades"] == 1 else "")
                + ("²" if sel[q].get("walk_split") else "")
                if q in sel
                else "—"
                for q in resolutions
            ]
            band = [sel[q] for q in resolutions if q in sel and 1400 <= q <= 2500]
            frame = [_spread(band, "total_ms"), _about_default(band, "total_ms")]
            spreads = [_spread(band, "raster_ms"), *frame]
            table_rows.append([name, spp, *cells, *spreads])
    if any(r["cascades"] == 1 for r in rows):
        notes.append("¹ one cascade: four grids of that size exceed the device's storage-block limit.")
    if any(r.get("walk_split") for r in rows):
        notes.append(
            "² rendered again over a finer grid: a list walk passed the driver's loop budget "
            '(`extra["walk_split"]`).'
        )
    table = markdown_table(
        [
            "scene",
            "spp",
            *[f"{q}²" for q in resolutions],
            "light raster spread 1400²–2500²",
            "frame spread 1400²–2500²",
            "frame against 2048²",
        ],
        table_rows,
    )
    width, height = payload["size"]
    body = (
        f"## Light-grid resolution sweep (Figure 9), {width}×{height}\n\n{device_line(payload['device'])}\n"
        f"Command: `{payload['command']}`. Cells: the light-raster pass (ms, median of {payload['repeats']} "
        "frames), as in the paper's figure; spread = max ÷ min − 1 over 1400²–2500², of the light "
        "raster and of the whole frame; *frame against 2048²*: the fastest and slowest frame over "
        "1400²–2500² against the frame at the 2048² default (the goal is the 1-spp frame within "
        "±20 %: read as within 20 % of the default's, the last column; read as max ÷ min ≤ 1.2, "
        "the one before).\n\n"
        f"{table}\n\n{' '.join(notes)}\n\n"
        "![light resolution sweep](../bench/results/sweep_light_resolution.png)\n"
    )
    update_docs_section("sweep_light_resolution", body)


def plot(payload: dict) -> Path:
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, spp in zip(axes, (32, 1), strict=True):
        for name in payload["scenes"]:
            pts = [
                (r["resolution"], r["raster_ms"])
                for r in payload["rows"]
                if r["scene"] == name and r["spp"] == spp
            ]
            if pts:
                ax.plot(*zip(*pts, strict=True), marker="o", label=name)
        ax.set_xscale("log", base=2)
        ax.axvspan(1400, 2500, alpha=0.1)
        ax.set_title(f"{spp} spp")
        ax.set_xlabel("light grid side (texels)")
        ax.set_ylabel("light raster ms")
        ax.legend(fontsize=8)
    return save_figure(plt, fig, "sweep_light_resolution")


def main(argv: list[str] | None = None) -> int:
    parser = bench_parser(__doc__, **PARSER)
    parser.add_argument("--resolutions", default=RESOLUTIONS)
    parser.add_argument("--scenes", default="terrain,sunset_city")
    args = parser.parse_args(argv)
    if args.docs_only:
        return republish("sweep_light_resolution", plot, write_docs)
    width, height = parse_size(args.size)
    resolutions = [int(q) for q in args.resolutions.split(",")]
    names = args.scenes.split(",")
    rows = []
    with izb.ShadowRenderer(width, height) as r:
        device = device_summary(r.device_info)
        for name in names:
            ps = scenes.get(name)
            for spp in (1, 32):
                for res in resolutions:
                    settings = settings_for(r, spp, res, ps.light)
                    try:
                        times, result = measure(r, ps, settings, args.repeats)
                    except IzbLimitError as exc:
                        print(f"{name} {spp} spp {res}: skipped ({exc})")
                        continue
                    rows.append(
                        {
                            "scene": name,
                            "spp": spp,
                            "resolution": res,
                            "cascades": settings.cascades,
                            "raster_ms": times.get("light_raster", 0.0),
                            "total_ms": times["total"],
                            "light_fragments": result.counters["light_fragments"],
                            "visibility_tests": result.counters["visibility_tests"],
                            "walk_split": result.extra.get("walk_split"),
                        }
                    )
                    print(
                        f"{name:13s} {spp:2d} spp {res:5d}²: raster {rows[-1]['raster_ms']:8.1f} ms",
                        flush=True,
                    )
    payload = make_payload(
        "sweep_light_resolution",
        argv,
        device,
        size=[width, height],
        resolutions=resolutions,
        scenes=names,
        repeats=args.repeats,
        rows=rows,
    )
    return publish("sweep_light_resolution", payload, args.no_docs, plot, write_docs)


if __name__ == "__main__":
    raise SystemExit(main())
