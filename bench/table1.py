"""Table 1 of the paper for our scene suite: per-step times and the work done, 32 spp (1 spp).

At 1920x1080 with the default settings (4 cascades of 2048², every optimisation on), for each
scene: the time of each pass, light-space fragments, visibility tests, tests per fragment and
per pixel. Writes bench/results/table1.json, bench/results/table1.png and the "table1"
section of docs/benchmarks.md.

    python bench/table1.py
    python bench/table1.py --size 640x360 --scenes wires --repeats 1 --no-docs     # quick look
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import (
    PASSES,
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
from izbshadow.settings import auto_light_resolution

SCENES = ["ground_sphere", "wires", "hairball", "grass", "sunset_city", "terrain"]


PARSER = {"scenes": SCENES}  # bench_parser options


def run(r: izb.ShadowRenderer, name: str, repeats: int) -> dict:
    ps = scenes.get(name)
    row = {"scene": name, "triangles": ps.scene.triangle_count}
    for spp in (32, 1):
        # The paper's system, on every device.
        settings = izb.Settings(spp=spp, cascades=4, light_walk="raster", pipelining=True)
        times, res = measure(r, ps, settings, repeats)
        # The list statistics read every texel's length back: from one more frame, untimed.
        stats = r.render(ps.scene, ps.camera, ps.light, settings.replace(statistics=True)).statistics
        row[f"spp{spp}"] = {
            "ms": times,
            "clock": res.clock,
            "table1": res.table1,
            "counters": res.counters,
            "statistics": stats,
        }
    return row


def longest_lists(d: dict) -> str:
    """Each frustum's longest list, 'a/b/c/d'."""
    return "/".join(str(f["max"]) for f in d.get("statistics", {}).get("frusta", [])) or "-"


CLOCKS = {"wall": "wall clock after `ctx.finish()` per pass", "gpu": "GL timer queries per pass"}


def both(row: dict, key) -> str:
    """'32 spp value (1 spp value)', the paper's layout."""
    a, b = key(row["spp32"]), key(row["spp1"])
    fmt = (lambda v: f"{v:,.1f}") if isinstance(a, float) else (lambda v: f"{v:,}")
    return f"{fmt(a)} ({fmt(b)})"


def per(row: dict, key: str) -> str:
    return f"{row['spp32']['table1'][key]:.2f} ({row['spp1']['table1'][key]:.2f})"


def write_docs(payload: dict) -> None:
    rows = payload["rows"]
    table = markdown_table(
        [
            "scene, triangles",
            *[f"{p} ms" for p in PASSES],
            "total ms",
            "light-space frags (M)",
            "vis tests (M)",
            "tests / frag",
            "tests / pixel",
            "longest list per cascade",
            "IZB nodes / valid px",
        ],
        [
            [f"{r['scene']}, {r['triangles']:,}"]
            + [both(r, lambda d, p=p: d["ms"].get(p, 0.0)) for p in PASSES]
            + [
                both(r, lambda d: d["ms"]["total"]),
                both(r, lambda d: d["table1"]["light_fragments"] / 1e6),
                both(r, lambda d: d["table1"]["visibility_tests"] / 1e6),
                per(r, "tests_per_fragment"),
                per(r, "tests_per_pixel"),
                f"{longest_lists(r['spp32'])} ({longest_lists(r['spp1'])})",
                both(r, lambda d: round(d.get("statistics", {}).get("nodes_per_pixel", 0.0), 2)),
            ]
            for r in rows
        ],
    )
    width, height = payload["size"]
    grid = auto_light_resolution(width, height)  # the default light grid at this size
    clock = rows[0]["spp32"].get("clock", "wall") if rows else "wall"
    body = (
        f"## Table 1: per-step times and work, 32 spp (1 spp), {width}×{height}\n\n"
        f"{device_line(payload['device'])}\nCommand: `{payload['command']}`. Median of "
        f"{payload['repeats']} frames; default settings (4 cascades of {grid}², approximate "
        f"insertion, every optimisation on). Times are {CLOCKS.get(clock, clock)}. List lengths "
        "are as built, before node removal, from one more frame (`Settings(statistics=True)`; the "
        "JSON holds each cascade's mean, standard deviation and histogram).\n\n"
        f"{table}\n\n![table 1](../bench/results/table1.png)\n"
    )
    update_docs_section("table1", body)


def plot(payload: dict) -> Path:
    plt = pyplot()
    rows = payload["rows"]
    fig, axes = plt.subplots(1, 2, figsize=(12, 0.5 * len(rows) + 2), sharey=True)
    for ax, spp in zip(axes, (32, 1), strict=True):
        left = [0.0] * len(rows)
        for p in PASSES:
            widths = [r[f"spp{spp}"]["ms"].get(p, 0.0) for r in rows]
            ax.barh([r["scene"] for r in rows], widths, left=left, label=p)
            left = [a + b for a, b in zip(left, widths, strict=True)]
        ax.set_title(f"{spp} spp")
        ax.set_xlabel("ms per frame")
    axes[0].legend(loc="lower right", fontsize=8)
    fig.suptitle(f"Per-pass time, {payload['size'][0]}x{payload['size'][1]}, {payload['device']['renderer']}")
    return save_figure(plt, fig, "table1")


def main(argv: list[str] | None = None) -> int:
    parser = bench_parser(__doc__, **PARSER)
    args = parser.parse_args(argv)
    if args.docs_only:
        return republish("table1", plot, write_docs)
    width, height = parse_size(args.size)
    rows = []
    with izb.ShadowRenderer(width, height) as r:
        device = device_summary(r.device_info)
        for name in args.scenes.split(","):
            rows.append(run(r, name, args.repeats))
            row = rows[-1]
            print(
                f"{name:13s} total {both(row, lambda d: d['ms']['total'])} ms  "
                f"frags {both(row, lambda d: d['table1']['light_fragments'])}  "
                f"tests {both(row, lambda d: d['table1']['visibility_tests'])}",
                flush=True,
            )
    payload = make_payload(
        "table1",
        argv,
        device,
        size=[width, height],
        repeats=args.repeats,
        rows=rows,
    )
    return publish("table1", payload, args.no_docs, plot, write_docs)


if __name__ == "__main__":
    raise SystemExit(main())
