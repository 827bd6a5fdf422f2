"""Frame times over a camera and light animation (the paper's Figure 8, right).

300 frames of the terrain scene at 1920x1080: the camera orbits and the sun moves from morning
to evening, default settings (1 spp; --spp 32 for multi-sample). Reports mean, min, max and
max ÷ min (the paper's concern: IZB frame times used to vary 100:1). Writes
bench/results/animation.json, .png and the docs section.

    python bench/animation.py
    python bench/animation.py --size 320x180 --frames 20 --no-docs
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
    parse_size,
    publish,
    pyplot,
    republish,
    save_figure,
    update_docs_section,
)

import izbshadow as izb
from izbshadow import scenes

PARSER = {"repeats": None}  # bench_parser options


def keyframe(ps: scenes.ProceduralScene, t: float) -> tuple[izb.Camera, izb.DirectionalLight]:
    """Camera and sun at animation time t in [0, 1)."""
    target = np.asarray(ps.camera.target)
    offset = np.asarray(ps.camera.eye) - target
    radius = np.linalg.norm(offset[[0, 2]])
    angle = np.arctan2(offset[2], offset[0]) + 0.8 * np.sin(2 * np.pi * t)
    eye = target + np.array([radius * np.cos(angle), offset[1], radius * np.sin(angle)])
    sun_azimuth = np.radians(40 + 100 * t)
    sun_elevation = np.radians(12 + 40 * np.sin(np.pi * t))
    direction = -np.array(
        [
            np.cos(sun_elevation) * np.cos(sun_azimuth),
            np.sin(sun_elevation),
            np.cos(sun_elevation) * np.sin(sun_azimuth),
        ]
    )
    return izb.Camera.look_at(eye, target, fov_y=ps.camera.fov_y), izb.DirectionalLight(direction)


def write_docs(payload: dict) -> None:
    s = payload["summary"]
    table = markdown_table(
        ["frames", "spp", "mean ms", "min ms", "max ms", "max ÷ min"],
        [[payload["frames"], payload["spp"], s["mean"], s["min"], s["max"], s["max_over_min"]]],
    )
    width, height = payload["size"]
    body = (
        f"## Animation: frame times over {payload['frames']} frames (Figure 8, right), {width}×{height}\n\n"
        f"{device_line(payload['device'])}\nCommand: `{payload['command']}`. Scene "
        f"`{payload['scene']}`; the camera orbits and the sun moves from morning to evening. "
        "Frame time = the GPU passes (wall clock after `ctx.finish()`).\n\n"
        f"{table}\n\n![animation](../bench/results/animation.png)\n"
    )
    update_docs_section("animation", body)


def plot(payload: dict) -> Path:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.plot(payload["frame_ms"], lw=1)
    ax.set_xlabel("frame")
    ax.set_ylabel("ms")
    ax.set_ylim(bottom=0)
    ax.set_title(f"{payload['scene']}, {payload['spp']} spp, {payload['device']['renderer']}")
    return save_figure(plt, fig, "animation")


def main(argv: list[str] | None = None) -> int:
    parser = bench_parser(__doc__, **PARSER)
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--scene", default="terrain")
    parser.add_argument("--spp", type=int, default=1)
    args = parser.parse_args(argv)
    if args.docs_only:
        return republish("animation", plot, write_docs)
    width, height = parse_size(args.size)
    ps = scenes.get(args.scene)
    settings = izb.Settings(spp=args.spp)
    frame_ms = []
    with izb.ShadowRenderer(width, height) as r:
        device = device_summary(r.device_info)
        cam, light = keyframe(ps, 0.0)
        r.render(ps.scene, cam, light, settings)  # compile, untimed
        for i in range(args.frames):
            cam, light = keyframe(ps, i / args.frames)
            frame_ms.append(r.render(ps.scene, cam, light, settings).timings_ms["total"])
            if i % 25 == 0:
                print(f"frame {i:4d}: {frame_ms[-1]:7.1f} ms", flush=True)
    arr = np.array(frame_ms)
    summary = {
        "mean": float(arr.mean()),
        "min": float(arr.min()),
        "max": float(arr.max()),
        "max_over_min": float(arr.max() / arr.min()),
    }
    payload = make_payload(
        "animation",
        argv,
        device,
        size=[width, height],
        frames=args.frames,
        scene=args.scene,
        spp=args.spp,
        frame_ms=frame_ms,
        summary=summary,
    )
    print(summary)
    return publish("animation", payload, args.no_docs, plot, write_docs)


if __name__ == "__main__":
    raise SystemExit(main())
