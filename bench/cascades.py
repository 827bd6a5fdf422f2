"""Where cascades pay: the longest list against the cascade count, by view (paper 6.4), and
what hot-spot frusta (Settings.hot_spots) add to them.

Cascades split the visible depth range, so what they can cut depends on how far that range
spreads. This runs 1-4 cascades over the sunset city from above (its default view: the visible
distances spread little), from the ground at four sides of the city (its ``view="ground"`` camera
turned about the city's centre: they spread far; the sun behind, beside and ahead of the
viewer), and the terrain; 1 spp and 32 spp at 1920x1080. Reports the longest list, the tests
per pixel, the frame time and the visible distances' spread. Then the hot-spot rows: the city
from above (its default 4° sun and a 0.5° one) and from the ground, 1 and 32 spp (exact
insertion: a mask that no grid changes): the longest list over one frustum, four cascades, and
four cascades plus hot spots, with frame times (goal: >= 4x shorter than one frustum in every
view, frames no slower than four cascades alone). Writes bench/results/cascades.json, a plot and
the "cascades" and "hot_spots" sections of docs/benchmarks.md.

    python bench/cascades.py
    python bench/cascades.py --size 320x180 --repeats 1 --no-docs     # quick look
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

CASCADES = (1, 2, 3, 4)


def turned(ps: scenes.ProceduralScene, degrees: float, label: str) -> scenes.ProceduralScene:
    """``ps`` with its camera turned ``degrees`` about the vertical axis through the origin."""
    a = np.radians(degrees)
    turn = np.array([[np.cos(a), 0.0, np.sin(a)], [0.0, 1.0, 0.0], [-np.sin(a), 0.0, np.cos(a)]])
    cam = ps.camera
    camera = izb.Camera.look_at(turn @ cam.eye, turn @ cam.target, fov_y=cam.fov_y)
    return scenes.ProceduralScene(ps.scene, camera, ps.light, label, {**ps.params, "turn": degrees})


def cases() -> list[scenes.ProceduralScene]:
    ground = scenes.sunset_city(view="ground")
    aerial = scenes.sunset_city()
    return [
        scenes.ProceduralScene(
            aerial.scene, aerial.camera, aerial.light, "sunset_city aerial", aerial.params
        ),
        *(turned(ground, deg, f"sunset_city ground {deg}°") for deg in (0, 90, 180, 270)),
        scenes.get("terrain"),
    ]


def eye_depths(res: izb.RenderResult) -> tuple[float, float]:
    """Nearest and furthest eye distance along the view axis over the valid pixels."""
    points = res.position_local[res.valid].astype(np.float64) + res.origin
    depth = -(points @ res.view[2, :3] + res.view[2, 3])
    return float(depth.min()), float(depth.max())


def write_docs(payload: dict) -> None:
    rows = payload["rows"]
    width, height = payload["size"]
    table_rows = []
    spps = sorted({r["spp"] for r in rows})
    for case in payload["cases"]:
        for spp in spps:
            sel = {r["cascades"]: r for r in rows if r["case"] == case and r["spp"] == spp}
            if not sel:
                continue
            one, four = sel[1], sel[max(sel)]
            near, far = one["eye_depths"]
            table_rows.append(
                [
                    case,
                    spp,
                    f"{near:.1f}–{far:.1f} ({far / near:.1f}×)",
                    " / ".join(str(sel[c]["max_list_length"]) for c in sorted(sel)),
                    f"{one['max_list_length'] / four['max_list_length']:.2f}×",
                    " / ".join(f"{sel[c]['tests_per_pixel']:.1f}" for c in sorted(sel)),
                    " / ".join(f"{sel[c]['ms']:,.0f}" for c in sorted(sel)),
                ]
            )
    table = markdown_table(
        [
            "view",
            "spp",
            "visible distances (far ÷ near)",
            "longest list, 1 / 2 / 3 / 4 cascades",
            "1 ÷ 4",
            "tests per pixel",
            "frame ms",
        ],
        table_rows,
    )
    update_docs_section(
        "cascades",
        (
            f"## Where cascades pay, {width}×{height}\n\n{device_line(payload['device'])}\n"
            f"Command: `{payload['command']}`. Median of {payload['repeats']} frames; default "
            "settings but the cascade count. The longest list (which sets a GPU's divergence) and "
            "the tests do not depend on the device; the frame times here are llvmpipe's, where "
            "each cascade rasterises the scene again and divergence costs little.\n\n"
            f"![cascades](../bench/results/cascades.png)\n\n{table}\n"
        ),
    )


def plot(payload: dict) -> Path:
    plt = pyplot()
    from matplotlib import ticker

    spps = sorted({r["spp"] for r in payload["rows"]})
    fig, axes = plt.subplots(1, len(spps), figsize=(5.5 * len(spps), 4), squeeze=False)
    axes = axes[0]
    for ax, spp in zip(axes, spps, strict=True):
        for case in payload["cases"]:
            pts = sorted(
                (r["cascades"], r["max_list_length"])
                for r in payload["rows"]
                if r["case"] == case and r["spp"] == spp
            )
            if pts:
                ax.plot(*zip(*pts, strict=True), marker="o", label=case)
        ax.set_yscale("log")
        ax.set_yticks([2, 5, 10, 20, 50, 100, 200])
        ax.yaxis.set_major_formatter(ticker.ScalarFormatter())
        ax.yaxis.set_minor_formatter(ticker.NullFormatter())
        ax.set_xticks(CASCADES)
        ax.set_xlabel("cascades")
        ax.set_ylabel("longest list")
        ax.set_title(f"{spp} spp")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    return save_figure(plt, fig, "cascades")


HOT_SPOT_GRIDS = [("1 frustum", {"cascades": 1}), ("4 cascades", {"cascades": 4})]
HOT_SPOT_GRIDS += [("4 cascades + hot spots", {"cascades": 4, "hot_spots": True})]
HOT_SPOT_GRIDS += [("1 frustum + hot spots", {"cascades": 1, "hot_spots": True})]


def hot_spot_cases() -> list[scenes.ProceduralScene]:
    return [
        scenes.get("sunset_city"),
        scenes.get("sunset_city", sun_elevation=0.5),
        scenes.get("sunset_city", view="ground"),
    ]


def hot_spot_rows(r: izb.ShadowRenderer, spps: list[int], repeats: int) -> list[dict]:
    rows = []
    for ps in hot_spot_cases():
        label = f"{ps.name} {ps.params.get('view', 'aerial')}, sun {ps.params.get('sun_elevation', 4.0)}°"
        for spp in spps:
            # 8-32 spp: exact insertion in the samples' texels, whose lists keep shortening on the
            # hot spots' finer grids (the quad's stop at the overlap of footprints).
            base = izb.Settings(spp=spp)
            if spp > 1:
                base = base.replace(insertion="exact", exact_texels="samples")
            results = {}
            for name, change in HOT_SPOT_GRIDS:
                times, res = measure(r, ps, base.replace(**change), repeats)
                results[name] = (times["total"], res)
            masks = [res.visibility for _, res in results.values()]
            row = {
                "case": label,
                "spp": spp,
                "longest": {k: v[1].counters["max_list_length"] for k, v in results.items()},
                "ms": {k: v[0] for k, v in results.items()},
                "hot_spot_frusta": [
                    results[name][1].counters.get("hot_spot_frusta", 0) for name, _ in HOT_SPOT_GRIDS[2:]
                ],
                "same_mask": all(np.array_equal(m, masks[0]) for m in masks),
                # Sample bits that differ from one frustum's, the most over the other columns.
                "bits_changed": max(int(np.unpackbits((m ^ masks[0]).view(np.uint8)).sum()) for m in masks),
                "samples": int(results[HOT_SPOT_GRIDS[0][0]][1].counters["valid_pixels"]) * spp,
            }
            rows.append(row)
            print(f"hot spots, {label}, {spp} spp: longest {row['longest']}, ms {row['ms']}", flush=True)
    return rows


def same_mask_cell(row: dict) -> str:
    """'yes', or how many sample bits moved (rows from before the count was kept: '**no**')."""
    if row["same_mask"]:
        return "yes"
    if "bits_changed" not in row:
        return "**no**"
    return f"{row['bits_changed']:,} of {row['samples']:,} bits"


def write_hot_spot_docs(payload: dict) -> None:
    rows = payload.get("hot_spot_rows")
    if not rows:
        return
    names = [name for name, _ in HOT_SPOT_GRIDS]
    table = []
    for row in rows:
        one = row["longest"][names[0]]
        table.append(
            [
                row["case"],
                row["spp"],
                " / ".join(str(row["longest"][n]) for n in names),
                " / ".join(f"{one / max(row['longest'][n], 1):.1f}×" for n in names[1:]),
                " / ".join(str(n) for n in np.atleast_1d(row["hot_spot_frusta"])),
                " / ".join(f"{row['ms'][n]:,.0f}" for n in names),
                same_mask_cell(row),
            ]
        )
    width, height = payload["size"]
    body = (
        f"## Hot-spot frusta, {width}×{height}\n\n{device_line(payload['device'])}\n"
        f"Command: `{payload['command']}`. Median of {payload['repeats']} frames; 32 spp with exact "
        'insertion in the samples\' texels (`exact_texels="samples"`). Longest list over one frustum '
        "/ four cascades / four cascades plus `hot_spots=True` / one frustum plus hot spots, and "
        "how much shorter than one frustum (goal: >= 4× in every view); hot-spot frusta and frame "
        "times in the same order. *Same mask*: at 32 spp with the edge-mask table, which "
        "neighbouring triangle catches the table's miss at a line depends on which pairs a grid "
        'tests, so a few sample bits move between grids (with `mask_test="exact"` none do; '
        "docs/experiments.md):\n\n"
        + markdown_table(
            [
                "view",
                "spp",
                "longest list",
                "÷ (4 cascades, + hot spots, 1 + hot spots)",
                "hot-spot frusta",
                "frame ms",
                "same mask",
            ],
            table,
        )
        + "\n"
    )
    update_docs_section("hot_spots", body)


def write_all_docs(payload: dict) -> None:
    write_docs(payload)
    write_hot_spot_docs(payload)


def run_hot_spots_only(args: Any, argv: list[str] | None) -> int:
    """The hot-spot rows alone, into the last run's payload (its cascade rows and plot kept)."""
    import json

    from _common import RESULTS

    path = RESULTS / "cascades.json"
    payload = json.loads(path.read_text()) if path.exists() else {}
    width, height = parse_size(args.size)
    with izb.ShadowRenderer(width, height) as r:
        device = device_summary(r.device_info)
        rows = hot_spot_rows(r, [int(s) for s in args.spps.split(",")], args.repeats)
    payload["hot_spot_rows"] = rows
    hot = make_payload("cascades", argv, device, size=[width, height], repeats=args.repeats)
    payload.setdefault("device", device)
    payload["hot_spot_run"] = {k: hot[k] for k in ("command", "device")}
    if args.no_docs:
        print(json.dumps(rows, indent=1))
        return 0
    path.write_text(json.dumps(payload, indent=2, sort_keys=True) + "\n")
    write_hot_spot_docs({**payload, **hot, "size": [width, height], "repeats": args.repeats})
    print(f"wrote {path} and the hot_spots section of docs/benchmarks.md")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = bench_parser(__doc__, repeats=2, quick=("--spps", "1"))
    parser.add_argument("--spps", default="1,32", help="comma-separated samples per pixel")
    parser.add_argument(
        "--hot-spots-only",
        action="store_true",
        help="run only the hot-spot rows, keeping the cascade rows of bench/results/cascades.json",
    )
    args = parser.parse_args(argv)
    if args.docs_only:
        return republish("cascades", plot, write_all_docs)
    if args.hot_spots_only:
        return run_hot_spots_only(args, argv)
    width, height = parse_size(args.size)
    spps = [int(s) for s in args.spps.split(",")]
    rows, labels = [], []
    with izb.ShadowRenderer(width, height) as r:
        device = device_summary(r.device_info)
        for ps in cases():
            labels.append(ps.name)
            for spp in spps:
                for cascades in CASCADES:
                    times, res = measure(r, ps, izb.Settings(spp=spp, cascades=cascades), args.repeats)
                    rows.append(
                        {
                            "case": ps.name,
                            "spp": spp,
                            "cascades": cascades,
                            "ms": times["total"],
                            "raster_ms": times.get("light_raster", 0.0),
                            "max_list_length": res.counters["max_list_length"],
                            "visibility_tests": res.counters["visibility_tests"],
                            "tests_per_pixel": res.table1["tests_per_pixel"],
                            "overflow": res.counters["overflow"],
                            "eye_depths": eye_depths(res),
                        }
                    )
                    print(
                        f"{ps.name:26s} {spp:2d} spp {cascades} cascades: {times['total']:8.1f} ms, "
                        f"longest list {res.counters['max_list_length']}",
                        flush=True,
                    )
        hot_rows = hot_spot_rows(r, spps, args.repeats)
    payload = make_payload(
        "cascades",
        argv,
        device,
        size=[width, height],
        repeats=args.repeats,
        cases=labels,
        rows=rows,
        hot_spot_rows=hot_rows,
    )
    return publish("cascades", payload, args.no_docs, plot, write_all_docs)


if __name__ == "__main__":
    raise SystemExit(main())
