"""What ``Settings(cascades=None, light_walk=None, pipelining=None)`` should pick on this device.

For each size, scene and spp: the frame ``total`` of the paper's choices (4 cascades, the raster
walk, software pipelining), and of one frustum with the raster, the compute walk and the hybrid
walk, without pipelining and (raster, hybrid) with it (medians of interleaved frames, so all
see the same machine), and the samples whose masks differ from the
paper's choices' (0 at 1 spp; approximate 32-spp insertion moves a few, docs/quality.md) with
each one's agreement with Embree shadow rays from the very sample points. The defaults in
izbshadow.settings.device_defaults come from this table: run it on a GPU before changing the
GPU's. Writes bench/results/device_defaults.json and the "device_defaults" section of
docs/benchmarks.md.

    python bench/device_defaults.py
    python bench/device_defaults.py --sizes 320x240 --scenes wires --spps 1 --repeats 1 --no-docs
"""

from __future__ import annotations

import sys
from pathlib import Path
from statistics import median
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np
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
from izbshadow import reference
from izbshadow.settings import device_defaults

SCENES = ["ground_sphere", "wires", "hairball", "grass", "sunset_city", "terrain"]
# "+p": with software pipelining (paper 6.8); the paper's choices have it.
CHOICES: dict[str, dict[str, Any]] = {
    "4 raster+p": {"cascades": 4, "light_walk": "raster", "pipelining": True},
    "1 raster": {"cascades": 1, "light_walk": "raster", "pipelining": False},
    "1 raster+p": {"cascades": 1, "light_walk": "raster", "pipelining": True},
    "1 compute": {"cascades": 1, "light_walk": "compute", "pipelining": False},
    "1 hybrid": {"cascades": 1, "light_walk": "hybrid", "pipelining": False},
    "1 hybrid+p": {"cascades": 1, "light_walk": "hybrid", "pipelining": True},
}
PAPER = "4 raster+p"


def label_of(cascades: int, light_walk: str, pipelining: bool) -> str:
    """The CHOICES label of these values (or a new one, where the table has none)."""
    wanted = {"cascades": cascades, "light_walk": light_walk, "pipelining": pipelining}
    found = [label for label, fields in CHOICES.items() if fields == wanted]
    return found[0] if found else f"{cascades} {light_walk}{'+p' if pipelining else ''}"


def differing_samples(a: np.ndarray, b: np.ndarray) -> int:
    return int(np.unpackbits((a ^ b).view(np.uint8)).sum())


def compare(renderer: izb.ShadowRenderer, ps: Any, spp: int, repeats: int) -> dict[str, Any]:
    """Interleaved frames of each choice: times, mask differences and agreement with Embree."""
    choices = {label: izb.Settings(spp=spp, **fields) for label, fields in CHOICES.items()}
    times, last = measure_interleaved(renderer, ps, choices, repeats)
    paper = last[PAPER]
    embree = reference.EmbreeScene(ps.scene)
    row: dict[str, Any] = {"spp": spp, "grid": paper.settings.light_resolution, "choices": {}}
    for label, res in last.items():
        truth = reference.visibility(ps.scene, res, ps.light, spp, embree=embree)
        row["choices"][label] = {
            "ms": median(times[label]),
            "differing_samples": differing_samples(res.visibility, paper.visibility),
            "agreement": reference.agreement(res.visibility, truth, res.valid, spp),
        }
    row["samples"] = int(paper.valid.sum()) * spp
    best = min(row["choices"], key=lambda k: row["choices"][k]["ms"])
    row["fastest"] = best
    default = device_defaults(renderer.pipeline.device_class, row["grid"])
    row["default"] = label_of(default.cascades, default.light_walk, default.pipelining)
    return row


def write_docs(payload: dict[str, Any]) -> None:
    # The run's own choices (older runs had fewer), the paper's first.
    labels = list(payload["rows"][0]["choices"]) if payload["rows"] else list(CHOICES)
    rows = []
    for r in payload["rows"]:
        paper_ms = r["choices"][labels[0]]["ms"]
        cells = [f"{r['choices'][k]['ms']:,.0f}" for k in labels]
        moved = max(r["choices"][k]["differing_samples"] for k in labels)
        worst = min(r["choices"][k]["agreement"] for k in labels)
        best = max(r["choices"][k]["agreement"] for k in labels)
        default_ms = r["choices"][r["default"]]["ms"] if r["default"] in r["choices"] else float("nan")
        rows.append(
            [
                r["size"],
                r["scene"],
                r["spp"],
                f"{r['grid']}²",
                *cells,
                r["fastest"],
                r["default"],
                f"{paper_ms / default_ms:.2f}×",
                f"{moved:,} of {r['samples']:,}",
                f"{worst * 100:.3f}–{best * 100:.3f} %",
            ]
        )
    table = markdown_table(
        [
            *("size", "scene", "spp", "grid"),
            *(f"{k} ms" for k in labels),
            *("fastest", "default", "paper ÷ default", "samples moved", "agree (range)"),
        ],
        rows,
    )
    update_docs_section(
        "device_defaults",
        (
            "## Device defaults: cascades, light walk and pipelining\n\n"
            f"{device_line(payload['device'])}\nCommand: `{payload['command']}`. Frame `total` (ms, "
            f"median of {payload['repeats']} interleaved frames) of 4 cascades with the raster walk "
            "and software pipelining (`+p`: the paper's choices), and one frustum with the raster, "
            "the compute and the hybrid walk, without pipelining and (`+p`) with it; "
            "*default* is what `Settings()` picks on this device "
            "(`izbshadow.settings.device_defaults`); *samples moved*: the most samples any choice's "
            "mask differs from the paper's choices' by; *agree*: valid (pixel, sample) pairs "
            "matching Embree shadow rays from the same sample points, over the three choices.\n\n"
            f"{table}\n"
        ),
    )


def main(argv: list[str] | None = None) -> int:
    parser = bench_parser(__doc__, size=None, scenes=SCENES, repeats=3, quick=("--sizes", "160x90"))
    parser.add_argument("--sizes", default="320x240,480x360,640x480,1920x1080", help="comma-separated WxH")
    parser.add_argument("--spps", default="1,32", help="comma-separated samples per pixel")
    args = parser.parse_args(argv)
    if args.docs_only:
        return republish("device_defaults", None, write_docs)

    def line(row: dict[str, Any]) -> str:
        times = ", ".join(f"{k} {v['ms']:.0f}" for k, v in row["choices"].items())
        return (
            f"{row['size']:>9s} {row['scene']:13s} {row['spp']:2d} spp grid {row['grid']:4d}: {times} ms; "
            f"fastest {row['fastest']}, default {row['default']}"
        )

    rows, device = sweep(
        args.sizes, args.scenes, args.spps, lambda r, ps, spp: compare(r, ps, spp, args.repeats), line
    )
    payload = make_payload("device_defaults", argv, device, repeats=args.repeats, rows=rows)
    return publish("device_defaults", payload, args.no_docs, None, write_docs)


if __name__ == "__main__":
    raise SystemExit(main())
