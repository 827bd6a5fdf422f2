"""Dataset frames per second: local processes and Ray actors, 1 and 2 of each, same spec.

    python bench/dataset_throughput.py            # 24 frames of 320x240, 1 spp
    python bench/dataset_throughput.py --frames 8 --no-docs

Writes bench/results/dataset_throughput.json and the "dataset_throughput" section of
docs/benchmarks.md (docs/datasets.md points there).
"""

from __future__ import annotations

import importlib.util
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import (
    bench_parser,
    device_line,
    device_summary,
    make_payload,
    markdown_table,
    publish,
    republish,
    update_docs_section,
)

import izbshadow as izb
from izbshadow.dataset import generate, generate_on_ray, load_spec

SPEC = """\
seed = 5
frames = {frames}
[output]
dir = "out"
[render]
size = [{width}, {height}]
spp = {spp}
settings = {{ light_resolution = 512, cascades = 2 }}
[[scenes]]
procedural = "wires"
[[scenes]]
procedural = "grass"
[camera]
azimuth = [-20, 20]
[light]
elevation = [20, 60]
"""


def write_docs(payload: dict) -> None:
    table = markdown_table(
        ["runner", "workers", "frames", "seconds", "frames/s"],
        [[r["runner"], r["workers"], r["frames"], r["seconds"], r["fps"]] for r in payload["rows"]],
    )
    w, h = payload["size"]
    update_docs_section(
        "dataset_throughput",
        (
            f"## Dataset throughput, {w}×{h}, {payload['spp']} spp\n\n{device_line(payload['device'])}\n"
            f"Command: `{payload['command']}`. The same spec (wires and grass, seeded views) rendered "
            "from scratch by each runner; frames/s includes writing the PNG, the EXR and the index, "
            "and each worker's start (its own GL context). On these 2 cores one llvmpipe renderer "
            f"already uses both, so more workers add little here.\n\n{table}\n"
        ),
    )


def main(argv: list[str] | None = None) -> int:
    parser = bench_parser(__doc__, size="320x240", repeats=None, quick=("--frames", "2"))
    parser.add_argument("--frames", type=int, default=24)
    parser.add_argument("--spp", type=int, default=1)
    args = parser.parse_args(argv)
    if args.docs_only:
        return republish("dataset_throughput", None, write_docs)
    if importlib.util.find_spec("ray") is None:
        raise SystemExit('dataset_throughput runs Ray actors too: pip install "izbshadow[ray]"')
    width, height = (int(v) for v in args.size.split("x"))
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for runner, workers in (("local", 1), ("local", 2), ("ray", 1), ("ray", 2)):
            folder = Path(tmp) / f"{runner}{workers}"
            folder.mkdir()
            (folder / "spec.toml").write_text(
                SPEC.format(frames=args.frames, width=width, height=height, spp=args.spp)
            )
            spec = load_spec(folder / "spec.toml")
            if runner == "local":
                report = generate(spec, workers=workers, progress=False)
            else:
                import ray

                ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, ignore_reinit_error=True)
                report = generate_on_ray(spec, actors=workers, chunk_size=4, progress=False)
                ray.shutdown()
            rows.append(
                {
                    "runner": runner,
                    "workers": workers,
                    "frames": report.rendered,
                    "seconds": report.seconds,
                    "fps": report.frames_per_second,
                }
            )
            print(
                f"{runner:5s} x{workers}: {report.rendered} frames in {report.seconds:.1f} s = "
                f"{report.frames_per_second:.2f} frames/s",
                flush=True,
            )
    with izb.ShadowRenderer(16, 16) as r:
        device = device_summary(r.device_info)
    payload = make_payload(
        "dataset_throughput",
        argv,
        device,
        size=[width, height],
        spp=args.spp,
        rows=rows,
    )
    return publish("dataset_throughput", payload, args.no_docs, None, write_docs)


if __name__ == "__main__":
    raise SystemExit(main())
