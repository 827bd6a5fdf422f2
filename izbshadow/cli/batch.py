"""The batch subcommands of ``izbshadow``: ``dataset`` and ``bench``."""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

EXIT_OK, EXIT_FAILURE = 0, 1


class UsageError(Exception):
    """Bad command-line input; the CLI exits with code 2."""


BENCHES = (
    "core",
    "spp32",
    "table1",
    "table2",
    "ablation",
    "sweep_resolution",
    "sweep_light_resolution",
    "animation",
    "scale",
    "cascade_splits",
    "cascades",
    "light_grid_default",
    "texels_per_pixel",
)
QUICK = {
    "sweep_resolution": ["--sizes", "160x90,320x180", "--scenes", "wires"],
    "sweep_light_resolution": ["--size", "320x180", "--resolutions", "256,512", "--scenes", "wires"],
    "animation": ["--size", "160x90", "--frames", "8"],
    "scale": ["--size", "160x90", "--cases", "tentacles:5000", "--repeats", "1"],
    "cascade_splits": ["--size", "160x90", "--grid", "3", "--refine", "0", "--spps", "1", "--repeats", "1"],
    "cascades": ["--size", "160x90", "--spps", "1", "--repeats", "1"],
    "light_grid_default": ["--sizes", "160x90", "--scenes", "wires", "--repeats", "1"],
    "texels_per_pixel": ["--size", "160x90", "--scenes", "wires", "--repeats", "1", "--limits", "4"],
}


def run_dataset(args: argparse.Namespace) -> int:
    from izbshadow.dataset import generate, load_spec

    spec = load_spec(args.spec)
    if args.out:  # a folder (relative to the working directory) or an fsspec URL
        spec = spec.with_output(args.out)
    if args.workers < 1:
        raise UsageError(f"--workers must be >= 1, got {args.workers}")
    if getattr(args, "ray", None) is not None:
        from izbshadow.dataset import generate_on_ray

        address = None if args.ray == "local" else args.ray
        report = generate_on_ray(
            spec,
            address=address,
            actors=args.workers if args.workers > 1 else None,
            chunk_size=args.chunk,
            progress=not args.no_progress,
            backend=args.backend,
        )
    else:
        report = generate(spec, workers=args.workers, progress=not args.no_progress, backend=args.backend)
    summary = {
        "out": spec.location,
        "total": report.total,
        "rendered": report.rendered,
        "skipped": report.skipped,
        "seconds": round(report.seconds, 3),
        "frames_per_second": round(report.frames_per_second, 3),
    }
    if args.json:
        print(json.dumps(summary))
    else:
        index = spec.storage().describe("index.jsonl")
        print(
            f"{report.rendered} frames rendered, {report.skipped} already done, of {report.total}; "
            f"{report.frames_per_second:.2f} frames/s; index: {index}"
        )
    return EXIT_OK


def run_bench(args: argparse.Namespace) -> int:
    import subprocess

    folder = Path.cwd() / "bench"
    if not (folder / "_common.py").exists():
        folder = Path(__file__).resolve().parents[1] / "bench"
    if not (folder / "_common.py").exists():
        raise UsageError("the benchmarks live in the repository's bench/ folder: run from a clone")
    names = args.names or list(BENCHES)
    unknown = [n for n in names if n not in BENCHES]
    if unknown:
        raise UsageError(f"unknown benchmark(s) {unknown}; choose from {', '.join(BENCHES)}")
    env = dict(os.environ)
    if args.quick:
        # Smoke runs write their results aside, never over the measured ones.
        env["IZBSHADOW_BENCH_RESULTS"] = tempfile.mkdtemp(prefix="izbshadow-bench-")
        print(f"quick run: results go to {env['IZBSHADOW_BENCH_RESULTS']}")
    for name in names:
        extra = []
        if args.quick:
            extra = [
                *QUICK.get(name, ["--size", "160x90", "--scenes", "wires", "--repeats", "1"]),
                "--no-docs",
            ]
        print(f"== bench/{name}.py {' '.join(extra)}", flush=True)
        done = subprocess.run([sys.executable, str(folder / f"{name}.py"), *extra], check=False, env=env)
        if done.returncode != 0:
            print(f"izbshadow: error: bench/{name}.py exited with {done.returncode}", file=sys.stderr)
            return EXIT_FAILURE
    return EXIT_OK
