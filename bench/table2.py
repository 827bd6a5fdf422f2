"""Table 2 of the paper: the list walk against the device's speed of light for the same tests.

For each scene at 1920x1080 (default settings): the light raster's visibility tests and time,
then exactly those tests run one per thread by a compute pass (`ShadowRenderer.speed_of_light`),
and our throughput as a fraction of it. 32 spp and 1 spp. In the same run, the light raster
again with its fragments walking no list and with every fragment discarded (profiling stages
of `LightRasterPass`): what the walk costs, what the raster costs around it, and so the highest
fraction a free walk could reach on this device (the "ceiling"). Writes bench/results/table2.json,
bench/results/table2.png and the "table2" section of docs/benchmarks.md.

    python bench/table2.py
    python bench/table2.py --size 640x360 --scenes wires --repeats 1 --no-docs
    python bench/table2.py --light-walk compute     # the compute walk's fraction: table2_compute
"""

from __future__ import annotations

import sys
from pathlib import Path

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

SCENES = ["ground_sphere", "wires", "hairball", "grass", "sunset_city", "terrain"]
GAME_LIKE = ["ground_sphere", "grass", "sunset_city", "terrain"]  # the paper's "game scenes"


PARSER = {"scenes": SCENES}  # bench_parser options


def write_docs(payload: dict) -> None:
    rows = payload["rows"]
    compute = payload.get("light_walk") == "compute"
    headers = [
        "scene",
        "spp",
        "tests (M)",
        "speed of light ms",
        "speed of light tests/ms",
        "our walk ms" if compute else "our raster ms",
        "our tests/ms",
        "fraction",
    ]
    if not compute:  # the profiling stages are the raster's
        headers += ["raster, no walk ms", "geometry + raster only ms", "ceiling"]
    table_rows = []
    for r in rows:
        row = [
            r["scene"],
            r["spp"],
            r["tests"] / 1e6,
            r["speed_of_light_ms"],
            r["speed_of_light_tests_per_ms"],
            r["raster_ms"],
            r["raster_tests_per_ms"],
            f"{r['fraction'] * 100:.1f} %",
        ]
        if not compute:
            row += [
                r.get("no_walk_ms", "—"),
                r.get("no_fragments_ms", "—"),
                f"{r['speed_of_light_ms'] / r['no_walk_ms'] * 100:.0f} %" if "no_walk_ms" in r else "—",
            ]
        table_rows.append(row)
    table = markdown_table(headers, table_rows)
    game = [r["fraction"] for r in rows if r["spp"] == 32 and r["scene"] in GAME_LIKE]
    width, height = payload["size"]
    name = payload["benchmark"]
    if compute:
        title = "Table 2: speed of light, the compute walk"
        ours = (
            "Our time is the whole compute walk (tile z-cull, footprints, list walk and tests; "
            '`Settings(light_walk="compute")`)'
        )
        columns = ""
    else:
        title = "Table 2: speed of light"
        ours = (
            "Our time is the whole light-raster pass (rasterisation, early-z, list walk and tests), "
            "as in the paper"
        )
        columns = (
            " *Raster, no walk*: the same pass with fragments that walk no list; *geometry + "
            "raster only*: every fragment discarded at once; *ceiling*: speed-of-light ms ÷ no-walk "
            "ms, the fraction a list walk costing nothing would reach here."
        )
    clocks = sorted({r.get("clock", "wall") for r in rows})
    checks = [r.get("mask_mismatches") for r in rows]
    if checks and all(c == 0 for c in checks):
        masks = " Both passes' masks agree on every pixel of every row."
    elif any(c is not None for c in checks):
        masks = f" Pixels whose masks differ between the passes, per row: {checks}."
    else:
        masks = ""
    body = (
        f"## {title}, {width}×{height}\n\n{device_line(payload['device'])}\n"
        f"Command: `{payload['command']}`. A recording run lists every visibility test the list "
        "walk performs; a compute pass then runs exactly those tests one per thread (planes "
        f"precomputed per triangle) with the same mask update. {ours}. Median of "
        f"{payload['repeats']} runs each, timed with the {' and '.join(clocks)} clock.{masks} "
        "Mean fraction over the game-like scenes at 32 spp: "
        f"{np.mean(game) * 100 if game else float('nan'):.1f} % (the paper: 33 % on average, 75 % "
        f"at best).{columns}\n\n"
        f"{table}\n\n![table 2](../bench/results/{name}.png)\n"
    )
    update_docs_section(name, body)


def plot(payload: dict) -> Path:
    plt = pyplot()
    rows = payload["rows"]
    fig, ax = plt.subplots(figsize=(8, 4))
    names = sorted({r["scene"] for r in rows}, key=[r["scene"] for r in rows].index)
    x = np.arange(len(names))
    for k, spp in enumerate((32, 1)):
        vals = [
            next((r["fraction"] * 100 for r in rows if r["scene"] == n and r["spp"] == spp), 0) for n in names
        ]
        ax.bar(x + (k - 0.5) * 0.4, vals, 0.4, label=f"{spp} spp")
    ax.set_xticks(x, names, rotation=20)
    ax.set_ylabel("list walk / speed of light (%)")
    ax.legend()
    walk = ", compute walk" if payload.get("light_walk") == "compute" else ""
    ax.set_title(f"Fraction of speed of light{walk}, {payload['device']['renderer']}")
    return save_figure(plt, fig, payload["benchmark"])


def raster_without_walk(renderer: izb.ShadowRenderer, ps, settings: izb.Settings, repeats: int) -> dict:
    """The light raster's median ms with no list walk, and with no fragment shading at all."""
    out = {}
    try:
        for stage in ("no_walk", "no_fragments"):
            renderer.pipeline.light_raster.profile_stage = stage
            times, _ = measure(renderer, ps, settings, repeats)
            out[f"{stage}_ms"] = times["light_raster"]
    finally:
        renderer.pipeline.light_raster.profile_stage = "full"
    return out


def main(argv: list[str] | None = None) -> int:
    parser = bench_parser(__doc__, **PARSER)
    parser.add_argument(
        "--light-walk",
        choices=("raster", "compute"),
        default="raster",
        help="Settings.light_walk; compute writes table2_compute.json and its own docs section",
    )
    args = parser.parse_args(argv)
    bench_name = "table2" if args.light_walk == "raster" else "table2_compute"
    if args.docs_only:
        return republish(bench_name, plot, write_docs)
    width, height = parse_size(args.size)
    rows = []
    with izb.ShadowRenderer(width, height) as r:
        device = device_summary(r.device_info)
        for name in args.scenes.split(","):
            ps = scenes.get(name)
            for spp in (32, 1):
                settings = izb.Settings(spp=spp, cascades=4, light_walk=args.light_walk, pipelining=True)
                out = r.speed_of_light(ps.scene, ps.camera, ps.light, settings, repeats=args.repeats)
                if args.light_walk == "raster":  # the profiling stages are the raster's
                    out.update(raster_without_walk(r, ps, settings, args.repeats))
                rows.append({"scene": name, "spp": spp, **out})
                print(
                    f"{name:13s} {spp:2d} spp  tests {out['tests']:>11,}  "
                    f"SoL {out['speed_of_light_ms']:7.1f} ms "
                    f"({out['speed_of_light_tests_per_ms']:,.0f}/ms)  ours {out['raster_ms']:7.1f} ms "
                    f"({out['raster_tests_per_ms']:,.0f}/ms)  {out['fraction'] * 100:.1f} %  "
                    f"no walk {out.get('no_walk_ms', float('nan')):7.1f} ms  "
                    f"no fragments {out.get('no_fragments_ms', float('nan')):7.1f} ms  "
                    f"masks differ {out['mask_mismatches']}",
                    flush=True,
                )
    payload = make_payload(
        "table2",
        argv,
        device,
        size=[width, height],
        repeats=args.repeats,
        light_walk=args.light_walk,
        rows=rows,
    )
    payload["benchmark"] = bench_name  # names the results and docs section; the command is table2.py
    return publish(bench_name, payload, args.no_docs, plot, write_docs)


if __name__ == "__main__":
    raise SystemExit(main())
