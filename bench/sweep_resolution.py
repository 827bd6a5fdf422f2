"""Frame time against screen resolution, 720p to 2160p (the paper's Figure 8, left).

Scenes terrain and sunset_city (and whatever --scenes names), 1 spp and 32 spp, default
settings. The paper saw 1080p -> 2160p cost about 2x, not the 4x of the pixel count, thanks to
node removal. Writes bench/results/sweep_resolution.json, .png and the docs section.

    python bench/sweep_resolution.py
    python bench/sweep_resolution.py --sizes 320x180,640x360 --scenes wires --repeats 1 --no-docs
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

SIZES = "1280x720,1920x1080,2560x1440,3840x2160"

GRID = 2048  # light grid side at every screen size: the sweep varies the screen alone


PARSER = {"size": None, "quick": ("--sizes", "160x90,320x180", "--scenes", "wires")}  # bench_parser options


def cell(row: dict | None) -> str:
    """A table cell: milliseconds (and how many screen bands, if more than one), or why not."""
    if row is None:
        return "—"
    if not row["ms"]:
        return row["skipped"]
    bands = row.get("bands", 1)
    return f"{row['ms']:,.0f}" + (f" ({bands} bands)" if bands > 1 else "")


def write_docs(payload: dict) -> None:
    rows = payload["rows"]
    sizes = payload["sizes"]
    table_rows = []
    for name in payload["scenes"]:
        for spp in (1, 32):
            sel = {tuple(r["size"]): r for r in rows if r["scene"] == name and r["spp"] == spp}
            cells = [cell(sel.get(tuple(s))) for s in sizes]
            a, b = sel.get((1920, 1080)), sel.get((3840, 2160))
            both = a and b and a["ms"] and b["ms"]
            ratio = f"{b['ms'] / a['ms']:.2f}" if both else "—"
            raster = f"{b['passes']['light_raster'] / a['passes']['light_raster']:.2f}" if both else "—"
            table_rows.append([name, spp, *cells, ratio, raster])
    table = markdown_table(
        ["scene", "spp", *[f"{w}×{h} ms" for w, h in sizes], "2160p ÷ 1080p", "light raster 2160p ÷ 1080p"],
        table_rows,
    )
    body = (
        f"## Screen resolution sweep (Figure 8, left)\n\n{device_line(payload['device'])}\n"
        f"Command: `{payload['command']}`. Median of {payload['repeats']} frames, default settings "
        f"(4 cascades) but the light grids held at {GRID}² at every size (the default grows them with "
        "the image up to 2048² at 1080p). A frame whose per-pixel buffers pass this device's storage-block "
        "limit (llvmpipe: 128 MiB) renders in bands of rows (izbshadow.pipeline.bands); the cell says how "
        "many. The per-pixel passes (G-buffer, bounds, IZB build, shading) grow with the pixels; the "
        "light-space raster, the paper's subject, grows far less (last column).\n\n"
        f"{table}\n\n![resolution sweep](../bench/results/sweep_resolution.png)\n"
    )
    update_docs_section("sweep_resolution", body)


def plot(payload: dict) -> Path:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    for name in payload["scenes"]:
        for spp in (1, 32):
            pts = [
                (r["size"][0] * r["size"][1] / 1e6, r["ms"])
                for r in payload["rows"]
                if r["scene"] == name and r["spp"] == spp and r["ms"]
            ]
            if pts:
                ax.plot(*zip(*pts, strict=True), marker="o", label=f"{name}, {spp} spp")
    ax.set_xlabel("megapixels")
    ax.set_ylabel("ms per frame")
    ax.legend(fontsize=8)
    ax.set_title(f"Frame time vs resolution, {payload['device']['renderer']}")
    return save_figure(plt, fig, "sweep_resolution")


def main(argv: list[str] | None = None) -> int:
    parser = bench_parser(__doc__, **PARSER)
    parser.add_argument("--sizes", default=SIZES)
    parser.add_argument("--scenes", default="terrain,sunset_city")
    args = parser.parse_args(argv)
    if args.docs_only:
        return republish("sweep_resolution", plot, write_docs)
    sizes = [parse_size(s) for s in args.sizes.split(",")]
    names = args.scenes.split(",")
    rows = []
    with izb.ShadowRenderer(*sizes[0]) as r:
        device = device_summary(r.device_info)
        for name in names:
            ps = scenes.get(name)
            for spp in (1, 32):
                for size in sizes:
                    r.resize(*size)
                    try:
                        settings = izb.Settings(spp=spp, light_resolution=GRID)
                        times, last = measure(r, ps, settings, args.repeats)
                        row = {
                            "scene": name,
                            "spp": spp,
                            "size": list(size),
                            "ms": times["total"],
                            "passes": times,
                            "bands": len(last.extra.get("bands", [None])),
                            "walk_split": last.extra.get("walk_split"),
                        }
                    except IzbLimitError as exc:
                        row = {
                            "scene": name,
                            "spp": spp,
                            "size": list(size),
                            "ms": None,
                            "skipped": "over the storage-block limit",
                            "error": str(exc),
                        }
                    rows.append(row)
                    print(
                        f"{name:13s} {spp:2d} spp {size[0]}x{size[1]}: "
                        f"{row['ms'] if row['ms'] is None else round(row['ms'])} ms",
                        flush=True,
                    )
    payload = make_payload(
        "sweep_resolution",
        argv,
        device,
        sizes=[list(s) for s in sizes],
        scenes=names,
        repeats=args.repeats,
        rows=rows,
    )
    return publish("sweep_resolution", payload, args.no_docs, plot, write_docs)


if __name__ == "__main__":
    raise SystemExit(main())
