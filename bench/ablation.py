"""The gain of each optimisation, one switch at a time, next to the paper's figures.

For each scene at 1920x1080, the frame with every switch on (the default) against the frame
with one switch off, in the same run; gain = time(off) / time(on) - 1. Also checks that the
switch left the mask unchanged (it must: switches change speed only). Writes
bench/results/ablation.json, bench/results/ablation.png and the "ablation" section of
docs/benchmarks.md.

    python bench/ablation.py
    python bench/ablation.py --size 640x360 --scenes wires --repeats 1 --no-docs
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
# (label, the change that turns it off (or a function of the base settings giving it), the
# paper's measured gain)
SWITCHES = [
    ("z-cull prepass (5.4)", {"zcull": False}, "30-50 %"),
    # Fragments at the occluder's own depth less its slope, not its nearest (1 spp, sun only).
    ("sloped z-cull depth", {"sloped_zcull": False}, "(not in the paper)"),
    ("N.L culling (6.5)", {"nl_culling": False}, "10-15 %"),
    ("node removal (6.6)", {"node_removal": False}, "10-15 %"),
    ("unchanged masks (6.7)", {"skip_unchanged_masks": False}, "up to 14 %"),
    ("software pipelining (6.8)", {"pipelining": False}, "5-15 %"),
    # Approximate 32-spp insertion covers a little differently on another grid (its leak).
    ("4 cascades -> 1 (6.4)", {"cascades": 1}, "(scene-dependent)"),
    ("turned cascade grids (1 spp)", {"rotate_cascades": False}, "(not in the paper)"),
    ("GPU counters", {"counters": False}, "-"),
    # Paper 6.4: "culling geometry separately for each light frustum ... would improve
    # performance"; named there, not measured.
    ("per-frustum triangle cull (6.4)", {"frustum_culling": False}, "(suggested)"),
    # Occluders with every sample of the frustum on their light side (a ground plane).
    ("plane cull", {"plane_culling": False}, "(not in the paper)"),
    # The dilation switch: half a texel more than the mode needs (1 spp: 0.5, approximate
    # 32 spp: 1.0) costs fragments; at 1 spp it cannot change the mask.
    ("dilation +0.5 texel (6.1)", lambda s: {"dilation": s.effective_dilation + 0.5}, "-"),
    # Not an optimisation but the other way to walk: positive = the raster walk is faster.
    ("raster walk -> compute walk (5.5)", {"light_walk": "compute"}, "(not in the paper)"),
    # Small footprints walked on compute, the rest rasterised: positive = the raster is faster.
    ("raster walk -> hybrid walk (5.5)", {"light_walk": "hybrid"}, "(not in the paper)"),
    # What Settings() picks for this device (izbshadow.settings.device_defaults) against the
    # paper's choices: negative = the device's defaults are faster.
    ("paper's choices -> device defaults", {"cascades": None, "light_walk": None, "pipelining": None}, "-"),
    # Off by default: the conservative z-prepass (Tokuyoshi and Mizokuchi 2018; 1 spp here,
    # bench/prepass.py has 32 spp): positive = the frame is faster without it.
    ("conservative z-prepass, off -> on", {"conservative_prepass": True}, "2.4x at 4K (T&M 2018)"),
    # Off by default: frusta over the longest lists (bench/cascades.py has their lists).
    ("hot-spot frusta, off -> on", {"hot_spots": True}, "(NVIDIA shadow library)"),
    # Settings.outputs=(): the shade pass writes the masks only (readback is not in "total").
    ("every output -> masks only", {"outputs": ()}, "-"),
]
# The paper's system, every switch on: 4 cascades, the raster walk and software pipelining on
# every device.
BASE = {"cascades": 4, "light_walk": "raster", "pipelining": True}


PARSER = {"scenes": SCENES}  # bench_parser options


def run_scene(r: izb.ShadowRenderer, name: str, spp: int, repeats: int) -> list[dict]:
    ps = scenes.get(name)
    base_settings = izb.Settings(spp=spp, **BASE)
    base_ms, base = measure(r, ps, base_settings, repeats)
    out = []
    for label, change, paper in SWITCHES:
        if callable(change):
            change = change(base_settings)
        ms, res = measure(r, ps, base_settings.replace(**change), repeats)
        out.append(
            {
                "scene": name,
                "spp": spp,
                "switch": label,
                "paper": paper,
                "on_ms": base_ms["total"],
                "off_ms": ms["total"],
                "on_raster_ms": base_ms.get("light_raster", 0.0),
                "off_raster_ms": ms.get("light_raster", 0.0),
                "gain": ms["total"] / base_ms["total"] - 1,
                "mask_unchanged": bool(np.array_equal(res.visibility, base.visibility)),
            }
        )
    return out


def summarise(rows: list[dict]) -> list[list]:
    table = []
    for label, _, paper in SWITCHES:
        for spp in (1, 32):
            sel = [r for r in rows if r["switch"] == label and r["spp"] == spp]
            if not sel:
                continue
            gains = np.array([r["gain"] for r in sel])
            table.append(
                [
                    label,
                    spp,
                    paper,
                    f"{np.median(gains) * 100:+.1f} %",
                    f"{gains.min() * 100:+.1f} … {gains.max() * 100:+.1f} %",
                    "yes" if all(r["mask_unchanged"] for r in sel) else "NO",
                ]
            )
    return table


def write_docs(payload: dict) -> None:
    table = markdown_table(
        [
            "switch turned off",
            "spp",
            "paper's gain",
            "our gain (median)",
            "our range over scenes",
            "mask unchanged",
        ],
        summarise(payload["rows"]),
    )
    width, height = payload["size"]
    body = (
        f"## Ablation: each optimisation's gain, {width}×{height}\n\n{device_line(payload['device'])}\n"
        f"Command: `{payload['command']}`. Gain = frame time with the switch off ÷ with every "
        "switch on (the paper's system: 4 cascades, the raster walk) − 1, both measured in the "
        f"same run (median of {payload['repeats']} frames), "
        f"over the scenes {', '.join(payload['scenes'])}. A negative gain means the optimisation "
        "costs more than it saves on this device. The mask column checks every scene's "
        "visibility bit for bit (at 32 spp, approximate insertion's coverage depends on the grids "
        "and on which texels a footprint's edge reaches, so cascades and more dilation change "
        "its few leaking samples, and the compute walk a few in ten million).\n\n"
        f"{table}\n\n![ablation](../bench/results/ablation.png)\n"
    )
    update_docs_section("ablation", body)


def plot(payload: dict) -> Path:
    plt = pyplot()
    rows = payload["rows"]
    fig, ax = plt.subplots(figsize=(9, 4.5))
    labels = [s[0] for s in SWITCHES]
    y = np.arange(len(labels))
    for k, spp in enumerate((1, 32)):
        med = [
            np.median([r["gain"] * 100 for r in rows if r["switch"] == lab and r["spp"] == spp] or [0])
            for lab in labels
        ]
        ax.barh(y + (k - 0.5) * 0.4, med, 0.4, label=f"{spp} spp")
    ax.axvline(0, color="black", lw=0.8)
    ax.set_yticks(y, labels)
    ax.set_xlabel("gain of the optimisation (%; median over scenes)")
    ax.legend()
    return save_figure(plt, fig, "ablation")


def main(argv: list[str] | None = None) -> int:
    parser = bench_parser(__doc__, **PARSER)
    args = parser.parse_args(argv)
    if args.docs_only:
        return republish("ablation", plot, write_docs)
    width, height = parse_size(args.size)
    rows = []
    names = args.scenes.split(",")
    with izb.ShadowRenderer(width, height) as r:
        device = device_summary(r.device_info)
        for name in names:
            for spp in (1, 32):
                for row in run_scene(r, name, spp, args.repeats):
                    rows.append(row)
                    print(
                        f"{name:13s} {spp:2d} spp  {row['switch']:26s} gain {row['gain'] * 100:+6.1f} %  "
                        f"mask {'same' if row['mask_unchanged'] else 'CHANGED'}",
                        flush=True,
                    )
    payload = make_payload(
        "ablation",
        argv,
        device,
        size=[width, height],
        repeats=args.repeats,
        scenes=names,
        rows=rows,
    )
    return publish("ablation", payload, args.no_docs, plot, write_docs)


if __name__ == "__main__":
    raise SystemExit(main())
