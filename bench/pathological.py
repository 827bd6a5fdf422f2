"""Pathological work: the long-list cases must finish in bounded time (the reliability issue).

At 1920x1080: the sunset city at a 0.5-degree sun (lists stretch along the light: every pixel
of a street lands in a few texels) and at its default 4 degrees, and the hairball seen edge-on
against the light; 1 spp and 32 spp, one and four cascades (at 1 spp also four with unturned
grids). Reports the frame time and the longest list. Writes bench/results/pathological.json
and the "pathological" section of docs/benchmarks.md.

    python bench/pathological.py
    python bench/pathological.py --size 320x180 --no-docs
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
    republish,
    update_docs_section,
)

import izbshadow as izb
from izbshadow import scenes


def cases() -> list[tuple[str, scenes.ProceduralScene]]:
    city = scenes.sunset_city(sun_elevation=0.5)
    hair = scenes.get("hairball")
    # Edge-on: the camera looks along the light's direction, grazing the ball's silhouette.
    d = np.asarray(hair.light.direction)
    target = np.asarray(hair.camera.target)
    side = np.cross(d, [0.0, 1.0, 0.0])
    side /= np.linalg.norm(side)
    eye = target - 18 * d + 0.5 * side
    edge_on = scenes.ProceduralScene(
        hair.scene, izb.Camera.look_at(eye, target, fov_y=45), hair.light, "hairball edge-on", hair.params
    )
    # The default 4-degree sun too: the cascade goal is stated for the sunset city.
    return [
        ("sunset_city at 0.5°", city),
        ("sunset_city at 4°", scenes.sunset_city()),
        ("hairball edge-on", edge_on),
    ]


def write_docs(payload: dict) -> None:
    rows = payload["rows"]
    width, height = payload["size"]
    table = markdown_table(
        ["case", "spp", "cascades", "frame ms", "light raster ms", "longest list", "visibility tests"],
        [
            [
                x["case"],
                x["spp"],
                x["cascades"],
                x["ms"],
                x["raster_ms"],
                x["max_list_length"],
                x["visibility_tests"],
            ]
            for x in rows
        ],
    )
    update_docs_section(
        "pathological",
        (
            f"## Pathological work, {width}×{height}\n\n{device_line(payload['device'])}\nCommand: "
            f"`{payload['command']}`. Every frame finished; the list walk is bounded by the longest "
            "list (a list holds each pixel at most once per frustum, nodes are never relinked "
            "backwards, so a walk ends). Median of "
            f"{payload['repeats']} frames.\n\n{table}\n"
        ),
    )


def main(argv: list[str] | None = None) -> int:
    parser = bench_parser(__doc__, repeats=2)
    args = parser.parse_args(argv)
    if args.docs_only:
        return republish("pathological", None, write_docs)
    width, height = parse_size(args.size)
    rows = []
    with izb.ShadowRenderer(width, height) as r:
        device = device_summary(r.device_info)
        for label, ps in cases():
            for spp in (1, 32):
                # At 1 spp the cascades' grids are turned to their samples (rotate_cascades);
                # the unturned row shows what that adds.
                variants = [(1, True), (4, False), (4, True)] if spp == 1 else [(1, True), (4, True)]
                for cascades, turned in variants:
                    settings = izb.Settings(spp=spp, cascades=cascades, rotate_cascades=turned)
                    times, res = measure(r, ps, settings, args.repeats)
                    rows.append(
                        {
                            "case": label,
                            "spp": spp,
                            "cascades": cascades if turned or cascades == 1 else f"{cascades}, not turned",
                            "ms": times["total"],
                            "raster_ms": times.get("light_raster", 0.0),
                            "max_list_length": res.counters["max_list_length"],
                            "visibility_tests": res.counters["visibility_tests"],
                        }
                    )
                    print(
                        f"{label:22s} {spp:2d} spp {rows[-1]['cascades']} cascades: "
                        f"{times['total']:8.1f} ms, longest list {res.counters['max_list_length']}",
                        flush=True,
                    )
    payload = make_payload(
        "pathological",
        argv,
        device,
        size=[width, height],
        repeats=args.repeats,
        rows=rows,
    )
    return publish("pathological", payload, args.no_docs, None, write_docs)


if __name__ == "__main__":
    raise SystemExit(main())
