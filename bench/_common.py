"""Shared benchmark plumbing: device description, robust timing stats, JSON and docs output.

Speed is reported as ratios taken within one run (these machines are shared and noisy);
every table names the device and the command that made it.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
# IZBSHADOW_BENCH_RESULTS redirects results (smoke runs must not overwrite the measured ones);
# without it a --no-docs run writes to a temporary folder (see publish).
RESULTS_ENV = "IZBSHADOW_BENCH_RESULTS"
RESULTS = Path(os.environ.get(RESULTS_ENV, REPO / "bench" / "results"))
DOCS = REPO / "docs" / "benchmarks.md"


def device_summary(device_info: dict[str, Any]) -> dict[str, Any]:
    """The device and host a benchmark ran on."""
    try:
        cpu = next(
            line.split(":", 1)[1].strip()
            for line in Path("/proc/cpuinfo").read_text().splitlines()
            if line.startswith("model name")
        )
    except (OSError, StopIteration):
        cpu = platform.processor()
    return {
        "renderer": device_info.get("renderer"),
        "gl_version": device_info.get("gl_version"),
        "backend": device_info.get("backend"),
        "cpu": cpu,
        "cpu_count": os.cpu_count(),
        "python": sys.version.split()[0],
        "commit": _git_commit(),
    }


def _git_commit() -> str:
    """The source's commit: IZBSHADOW_COMMIT where the tree travelled without .git
    (bench/gpu_check.sh), else git's."""
    if os.environ.get("IZBSHADOW_COMMIT"):
        return os.environ["IZBSHADOW_COMMIT"]
    try:
        out = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=REPO, capture_output=True, text=True, check=True
        )
        return out.stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def timed(fn: Callable[[], Any], repeats: int) -> tuple[list[float], Any]:
    """Wall-clock milliseconds of ``repeats`` calls, and the last call's value."""
    times, value = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        value = fn()
        times.append((time.perf_counter() - start) * 1e3)
    return times, value


def median(values: list[float]) -> float:
    return float(statistics.median(values))


def write_json(name: str, payload: dict[str, Any]) -> Path:
    RESULTS.mkdir(parents=True, exist_ok=True)
    path = RESULTS / f"{name}.json"
    path.write_text(json.dumps(payload, indent=2, sort_keys=True) + "\n")
    return path


def markdown_table(headers: list[str], rows: list[list[Any]]) -> str:
    def cell(v: Any) -> str:
        if isinstance(v, float):
            return f"{v:,.1f}" if abs(v) >= 10 else f"{v:.3g}"
        if isinstance(v, int):
            return f"{v:,}"
        return str(v)

    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in rows]
    return "\n".join(lines)


def update_docs_section(section: str, body: str) -> None:
    """Replace the text between ``<!-- section:start -->`` and ``<!-- section:end -->``."""
    start, end = f"<!-- {section}:start -->", f"<!-- {section}:end -->"
    text = DOCS.read_text() if DOCS.exists() else "# Benchmarks\n"
    block = f"{start}\n{body.rstrip()}\n{end}"
    if start in text and end in text:
        head, rest = text.split(start, 1)
        _, tail = rest.split(end, 1)
        text = head + block + tail
    else:
        text = text.rstrip() + "\n\n" + block + "\n"
    DOCS.parent.mkdir(parents=True, exist_ok=True)
    DOCS.write_text(text)


PASSES = ("gbuffer", "bounds", "build_izb", "zcull", "light_raster", "shade")


def parse_size(text: str) -> tuple[int, int]:
    width, height = (int(v) for v in text.lower().split("x"))
    return width, height


def measure(renderer: Any, ps: Any, settings: Any, repeats: int) -> tuple[dict[str, float], Any]:
    """Median milliseconds per pass (and total) over ``repeats`` frames after one untimed frame,
    and the last frame's result."""
    import warnings

    from izbshadow.errors import IzbOverflowWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IzbOverflowWarning)
        renderer.render(ps.scene, ps.camera, ps.light, settings)
        frames = [renderer.render(ps.scene, ps.camera, ps.light, settings) for _ in range(repeats)]
    keys = set().union(*(f.timings_ms for f in frames))
    return {k: median([f.timings_ms.get(k, 0.0) for f in frames]) for k in keys}, frames[-1]


def measure_interleaved(
    renderer: Any, ps: Any, settings: dict[Any, Any], repeats: int
) -> tuple[dict[Any, list[float]], dict[Any, Any]]:
    """Frame ``total`` milliseconds of each of ``settings`` (a dict of labelled Settings), their
    frames interleaved so all see the same machine, after one untimed frame each (compiles,
    allocations); and each label's last result."""
    import warnings

    from izbshadow.errors import IzbOverflowWarning

    times: dict[Any, list[float]] = {k: [] for k in settings}
    last: dict[Any, Any] = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IzbOverflowWarning)
        for s in settings.values():
            renderer.render(ps.scene, ps.camera, ps.light, s)
        for _ in range(repeats):
            for k, s in settings.items():
                last[k] = renderer.render(ps.scene, ps.camera, ps.light, s)
                times[k].append(last[k].timings_ms["total"])
    return times, last


def pyplot():
    """matplotlib's pyplot on the Agg backend (headless), or a clear error."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:
        raise SystemExit('the benchmarks plot with matplotlib: pip install -e ".[bench]"') from exc
    return plt


def command_line(script: str, argv: list[str] | None) -> str:
    return (f"python bench/{script} " + " ".join(argv if argv is not None else sys.argv[1:])).strip()


def make_payload(name: str, argv: list[str] | None, device: dict[str, Any], **fields: Any) -> dict[str, Any]:
    """A benchmark's JSON payload: its name, the command that made it, the device, and ``fields``."""
    return {"benchmark": name, "command": command_line(f"{name}.py", argv), **fields, "device": device}


def device_line(device: dict[str, Any]) -> str:
    return (
        f"Device: {device['renderer']} ({device['gl_version']}, {device['backend']}) on "
        f"{device['cpu']} × {device['cpu_count']}; commit {device['commit']}."
    )


class _BenchParser(argparse.ArgumentParser):
    """argparse with ``--quick``: the benchmark's smoke-run arguments go before the command line's
    (so options given there win), and it implies ``--no-docs``."""

    quick_args: tuple[str, ...] = ()

    def parse_known_args(self, args: Any = None, namespace: Any = None) -> Any:
        argv = list(sys.argv[1:] if args is None else args)
        parsed, rest = super().parse_known_args(argv, namespace)
        if getattr(parsed, "quick", False):
            parsed, rest = super().parse_known_args([*self.quick_args, *argv], namespace)
            if parsed.docs_only:
                self.error("--quick runs the benchmark; --docs-only does not: give one of them")
            parsed.no_docs = True
        return parsed, rest


def bench_parser(
    doc: str,
    *,
    size: str | None = "1920x1080",
    scenes: list[str] | None = None,
    repeats: int | None = 3,
    quick: tuple[str, ...] = (),
) -> Any:
    """The options every benchmark shares: --size, --scenes, --repeats, --no-docs, --docs-only and
    --quick, whose arguments are a tiny --size, --scenes wires and --repeats 1 (those of them the
    benchmark has) and then ``quick`` (the benchmark's own options; later ones win)."""
    parser = _BenchParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    shared: list[str] = []
    if size is not None:
        parser.add_argument("--size", default=size, help=f"image size, WxH (default {size})")
        shared += ["--size", "160x90"]
    if scenes is not None:
        parser.add_argument("--scenes", default=",".join(scenes), help="comma-separated scene names")
        shared += ["--scenes", "wires"]
    if repeats is not None:
        parser.add_argument("--repeats", type=int, default=repeats, help="frames per measurement (median)")
        shared += ["--repeats", "1"]
    parser.quick_args = (*shared, *quick)
    parser.add_argument(
        "--no-docs",
        action="store_true",
        help=f"leave docs/benchmarks.md and bench/results alone: write the JSON and plot to a "
        f"temporary folder (or ${RESULTS_ENV})",
    )
    parser.add_argument(
        "--docs-only",
        action="store_true",
        help="rewrite the docs section (and plot) from the last JSON without running",
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help=f"a smoke run, implies --no-docs: {' '.join(parser.quick_args)} (options given win)",
    )
    return parser


def republish(name: str, plot: Callable[[dict], Path] | None, docs: Callable[[dict], None]) -> int:
    """--docs-only: the plot and the docs section again, from bench/results/<name>.json."""
    payload = json.loads((RESULTS / f"{name}.json").read_text())
    if plot is not None:
        plot(payload)
    docs(payload)
    return 0


def publish(
    name: str,
    payload: dict[str, Any],
    no_docs: bool,
    plot: Callable[[dict], Path] | None = None,
    docs: Callable[[dict], None] | None = None,
) -> int:
    """Write the JSON, the plot and (unless ``no_docs``) the docs section; print where.

    A ``no_docs`` run is a look, not a measurement to publish: unless $IZBSHADOW_BENCH_RESULTS
    names a folder, its JSON and plot go to a temporary one, so bench/results keeps the numbers
    docs/benchmarks.md quotes.
    """
    global RESULTS
    if no_docs and RESULTS_ENV not in os.environ:
        RESULTS = Path(tempfile.mkdtemp(prefix="izbshadow-bench-"))
    print(f"wrote {write_json(name, payload)}")
    if plot is not None:
        print(f"wrote {plot(payload)}")
    if docs is not None and not no_docs:
        docs(payload)
        print("updated docs/benchmarks.md")
    return 0


def save_figure(plt: Any, fig: Any, name: str) -> Path:
    """Save a matplotlib figure as bench/results/<name>.png and close it."""
    RESULTS.mkdir(parents=True, exist_ok=True)
    path = RESULTS / f"{name}.png"
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def scene_from_spec(spec: str) -> Any:
    """A built-in scene from ``"name"`` or ``"name:key=value,..."`` with ``;`` between pairs
    (``"sunset_city:view=ground"``); values are numbers where they parse as one."""
    from izbshadow import scenes

    name, _, rest = spec.partition(":")
    params: dict[str, Any] = {}
    for pair in filter(None, rest.split(";")):
        key, _, value = pair.partition("=")
        try:
            params[key] = float(value) if "." in value else int(value)
        except ValueError:
            params[key] = value
    return scenes.get(name, **params)


def sweep(
    sizes: str,
    scene_names: str,
    spps: str,
    case: Callable[[Any, Any, int], dict[str, Any]],
    line: Callable[[dict[str, Any]], str],
) -> tuple[list[dict[str, Any]], dict[str, Any] | None]:
    """Every (size, scene, spp) of the comma-separated lists, one renderer per size: the row
    ``case(renderer, scene, spp)`` gives, with its size and scene, printed by ``line``.
    Returns the rows and the device (None when nothing ran)."""
    import izbshadow as izb
    from izbshadow import scenes

    rows: list[dict[str, Any]] = []
    device = None
    for size in (parse_size(s) for s in sizes.split(",")):
        with izb.ShadowRenderer(*size) as r:
            device = device or device_summary(r.device_info)
            for name in scene_names.split(","):
                ps = scenes.get(name)
                for spp in (int(s) for s in spps.split(",")):
                    row = {"size": f"{size[0]}x{size[1]}", "scene": name, **case(r, ps, spp)}
                    rows.append(row)
                    print(line(row), flush=True)
    return rows, device
