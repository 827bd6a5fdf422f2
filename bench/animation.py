"""Frame times over a camera and light animation (the paper's Figure 8, right).

300 frames of the terrain scene at 1920x1080: the camera orbits and the sun moves from morning
to evening, default settings, at 1 and at 32 spp (--spp picks). Reports mean, min, max and
max ÷ min per spp (the paper's concern: IZB frame times used to vary 100:1). Writes
bench/results/animation.json, .png and the docs section.

    python bench/animation.py
    python bench/animation.py --size 320x180 --frames 20 --spp 1 --no-docs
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

PARSER = {"repeats": None, "quick": ("--frames", "8")}  # bench_parser options
SUMMARY = ("mean", "min", "max", "max_over_min")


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


def runs_of(payload: dict) -> list[dict]:
    """Each spp's run ({spp, frame_ms, summary}); a payload without ``runs`` (one spp) is one run."""
    if "runs" in payload:
        return payload["runs"]
    return [{"spp": payload["spp"], "frame_ms": payload["frame_ms"], "summary": payload["summary"]}]


def write_docs(payload: dict) -> None:
    table = markdown_table(
        ["frames", "spp", "mean ms", "min ms", "max ms", "max ÷ min"],
        [[payload["frames"], run["spp"], *(run["summary"][k] for k in SUMMARY)] for run in runs_of(payload)],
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
    for run in runs_of(payload):
        ax.plot(run["frame_ms"], lw=1, label=f"{run['spp']} spp")
    ax.set_xlabel("frame")
    ax.set_ylabel("ms")
    ax.set_ylim(bottom=0)
    ax.legend()
    ax.set_title(f"{payload['scene']}, {payload['device']['renderer']}")
    return save_figure(plt, fig, "animation")


def animate(renderer: izb.ShadowRenderer, ps: scenes.ProceduralScene, frames: int, spp: int) -> dict:
    """One spp's run: every frame's time and their summary."""
    settings = izb.Settings(spp=spp)
    cam, light = keyframe(ps, 0.0)
    renderer.render(ps.scene, cam, light, settings)  # compile, untimed
    frame_ms = []
    for i in range(frames):
        cam, light = keyframe(ps, i / frames)
        frame_ms.append(renderer.render(ps.scene, cam, light, settings).timings_ms["total"])
        if i % 25 == 0:
            print(f"{spp} spp, frame {i:4d}: {frame_ms[-1]:7.1f} ms", flush=True)
    arr = np.array(frame_ms)
    summary = {
        "mean": float(arr.mean()),
        "min": float(arr.min()),
        "max": float(arr.max()),
        "max_over_min": float(arr.max() / arr.min()),
    }
    print(f"{spp} spp: {summary}")
    return {"spp": spp, "frame_ms": frame_ms, "summary": summary}


def main(argv: list[str] | None = None) -> int:
    parser = bench_parser(__doc__, **PARSER)
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--scene", default="terrain")
    parser.add_argument("--spp", type=int, nargs="+", default=[1, 32])
    args = parser.parse_args(argv)
    if args.docs_only:
        return republish("animation", plot, write_docs)
    width, height = parse_size(args.size)
    ps = scenes.get(args.scene)
    with izb.ShadowRenderer(width, height) as r:
        device = device_summary(r.device_info)
        runs = [animate(r, ps, args.frames, spp) for spp in args.spp]
    payload = make_payload(
        "animation",
        argv,
        device,
        size=[width, height],
        frames=args.frames,
        scene=args.scene,
        runs=runs,
    )
    return publish("animation", payload, args.no_docs, plot, write_docs)


if __name__ == "__main__":
    raise SystemExit(main())
