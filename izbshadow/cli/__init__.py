"""The ``izbshadow`` command: render a scene to PNG/EXR and print timings, or describe the device.

Exit codes: 0 success; 2 bad usage or bad input (the message says what to change);
1 any other failure (no GL context, an unwritable file...). ``--debug`` adds tracebacks.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
import traceback
from pathlib import Path
from typing import TYPE_CHECKING, Any

from izbshadow.cli.batch import BENCH_DIR_ENV, BENCH_EXTRA, UsageError, run_bench, run_dataset
from izbshadow.errors import IzbError

if TYPE_CHECKING:
    from izbshadow.scenes import ProceduralScene

EXIT_OK, EXIT_FAILURE, EXIT_USAGE = 0, 1, 2

CLOCKS = {
    "wall": "wall clock, each pass bracketed by ctx.finish()",
    "gpu": "GPU timer queries",
}


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error message instead of the full usage block."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise UsageError(f"{message} (see '{self.prog} --help')")


def _size(text: str) -> tuple[int, int]:
    match = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not match or int(match[1]) <= 0 or int(match[2]) <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} is not WIDTHxHEIGHT (positive integers, e.g. 1920x1080)")
    return int(match[1]), int(match[2])


def _non_negative(text: str) -> int:
    if not text.strip().isdigit():
        raise argparse.ArgumentTypeError(f"{text!r} is not a non-negative integer")
    return int(text)


def build_parser() -> argparse.ArgumentParser:
    from izbshadow.scenes import NAMES
    from izbshadow.settings import Settings

    d = Settings()

    common = _Parser(add_help=False)
    common.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help="show tracebacks")
    common.add_argument("--json", action="store_true", help="print one JSON object instead of tables")
    common.add_argument(
        "--backend", choices=("egl", "osmesa", "auto"), default=None,
        help="headless GL backend (default: $IZBSHADOW_BACKEND, else auto = EGL then OSMesa)",
    )  # fmt: skip

    parser = _Parser(
        prog="izbshadow",
        description="Exact hard shadows with irregular z-buffers (Wyman et al. 2015), rendered headless.",
        epilog="Run 'izbshadow COMMAND --help' for a command's options.",
    )
    parser.add_argument("--debug", action="store_true", default=False, help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    render = sub.add_parser(
        "render", parents=[common], help="render a scene to an sRGB PNG and an EXR",
        description="Render a procedural scene or a mesh file with its default camera and light; "
        "write an sRGB PNG and (unless --no-exr) an EXR with colour, lit, visibility mask, depth "
        "and normals; print per-pass timings, work counters and the paper's Table 1 columns.",
    )  # fmt: skip
    render.add_argument(
        "--scene", required=True, metavar="NAME_OR_MESH_FILE",
        help=f"a procedural scene ({', '.join(NAMES)}) or a mesh file (.obj, .ply, .stl, .glb...)",
    )  # fmt: skip
    render.add_argument("--size", type=_size, default=(1920, 1080), metavar="WxH", help="default 1920x1080")
    render.add_argument("-o", "--output", metavar="PNG", help="PNG to write (default out/SCENE.png)")
    exr = render.add_mutually_exclusive_group()
    exr.add_argument("--exr", metavar="PATH", help="EXR to write (default: the PNG's path with .exr)")
    exr.add_argument("--no-exr", action="store_true", help="write the PNG only")
    add = render.add_argument
    add("--spp", type=int, metavar="N", help=f"visibility samples per pixel (default {d.spp})")
    add("--method", choices=("izb", "shadow_map"), help=f"shadow_map = the baseline (default {d.method})")
    add("--light-resolution", type=int, metavar="N", help="light grid side (default: scales with the image)")
    add(
        "--shadow-map-resolution",
        type=int,
        metavar="N",
        help="baseline map side (default: --light-resolution, else 2048)",
    )
    add("--pcf", type=int, choices=(1, 3, 5), help=f"baseline PCF taps per side (default {d.pcf})")
    add("--triangles", type=int, metavar="N", help="triangle budget of a procedural scene")
    add("--seed", type=_non_negative, metavar="N", help="random seed of the scene (default 0)")
    render.add_argument(
        "--warmup", type=_non_negative, default=1, metavar="N",
        help="untimed renders before the measured one, so timings exclude one-time setup such as "
        "shader compilation (default 1)",
    )  # fmt: skip
    render.set_defaults(handler=_render)

    info = sub.add_parser(
        "info", parents=[common], help="describe the OpenGL device izbshadow would use",
        description="Create a small renderer and print its backend, GL version, renderer, vendor, "
        "pipeline extensions and limits.",
    )  # fmt: skip
    info.set_defaults(handler=_info)

    dataset = sub.add_parser(
        "dataset", parents=[common], help="render a shadow dataset from a TOML spec",
        description="Render every frame of a dataset spec (docs/datasets.md): sRGB PNGs, EXRs with "
        "colour, lit, visibility mask, depth and normals, and an index.jsonl of every frame. "
        "Resumable: a re-run skips finished frames.",
    )  # fmt: skip
    dataset.add_argument("spec", metavar="SPEC.toml", help="the dataset spec")
    dataset.add_argument(
        "--workers",
        type=int,
        default=1,
        metavar="N",
        help="render in N processes, each with its own GL context (default 1)",
    )
    dataset.add_argument(
        "--out", metavar="DIR_OR_URL", help="output folder or fsspec URL (default: the spec's output.dir)"
    )
    dataset.add_argument("--no-progress", action="store_true", help="no progress bar")
    dataset.add_argument(
        "--ray", nargs="?", const="local", default=None, metavar="ADDRESS",
        help="render on a Ray cluster: no value = a local one, 'auto' = the cluster this node "
        "joined, or ray://HOST:PORT (pip install 'izbshadow[ray]')",
    )  # fmt: skip
    dataset.add_argument("--chunk", type=int, default=4, metavar="N", help="frames per Ray task (default 4)")
    dataset.set_defaults(handler=run_dataset)

    bench = sub.add_parser(
        "bench", help="list or run the benchmarks (bench/*.py of a clone of the repository)",
        description="List the benchmarks of a source checkout's bench/ folder, or run them: each "
        "writes bench/results/*.json, a plot and its section of docs/benchmarks.md. The scripts are "
        "not in the wheel: run from a clone of the repository (or an editable install of one), or "
        f"name one with --bench-dir or ${BENCH_DIR_ENV}. Running them needs "
        f'pip install "izbshadow[{BENCH_EXTRA}]".',
    )  # fmt: skip
    bench.add_argument("names", nargs="*", metavar="NAME", help="benchmarks to run (none: list them)")
    bench.add_argument("--all", action="store_true", help="run every benchmark found")
    bench.add_argument(
        "--quick", action="store_true",
        help="tiny sizes and one repeat, results in a temporary folder, docs untouched: a smoke run",
    )  # fmt: skip
    bench.add_argument(
        "--bench-dir", metavar="DIR",
        help=f"a clone's root or its bench/ folder (default: ${BENCH_DIR_ENV}, else the checkout "
        "holding the working directory, else the one izbshadow is installed from)",
    )  # fmt: skip
    bench.set_defaults(handler=run_bench)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    argv = sys.argv[1:] if argv is None else list(argv)
    debug = "--debug" in argv
    try:
        args = build_parser().parse_args(argv)
        debug = bool(getattr(args, "debug", False))
        return int(args.handler(args))
    except SystemExit as exc:  # --help
        return int(exc.code or 0) if isinstance(exc.code, (int, type(None))) else EXIT_USAGE
    except BrokenPipeError:  # e.g. piped into head: stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_FAILURE
    except UsageError as exc:
        return _fail(EXIT_USAGE, f"error: {exc}", debug)
    except ValueError as exc:  # includes IzbValueError and IzbLimitError
        return _fail(EXIT_USAGE, f"error: {exc}", debug)
    except (IzbError, OSError) as exc:
        return _fail(EXIT_FAILURE, f"error: {exc}", debug)
    except KeyboardInterrupt:
        return _fail(130, "interrupted", debug)
    except Exception as exc:
        hint = "" if debug else " (run with --debug for the traceback)"
        return _fail(EXIT_FAILURE, f"unexpected error: {type(exc).__name__}: {exc}{hint}", debug)


def _fail(code: int, message: str, debug: bool) -> int:
    if debug:
        traceback.print_exc()
    print(f"izbshadow: {message}", file=sys.stderr)
    return code


def _load_scene(args: argparse.Namespace) -> ProceduralScene:
    from izbshadow import scenes

    value = args.scene
    path = Path(value)
    if value in scenes.NAMES:
        params = {k: v for k, v in (("triangles", args.triangles), ("seed", args.seed)) if v is not None}
        return scenes.get(value, **params)
    if not (path.suffix or path.name != value or path.exists()):
        raise UsageError(
            f"unknown scene {value!r}; choose one of {', '.join(scenes.NAMES)} or give a mesh file path"
        )
    if args.triangles is not None:
        raise UsageError("--triangles applies to procedural scenes only; drop it for a mesh file")
    if not path.is_file():
        raise UsageError(
            f"mesh file {value!r} does not exist; give an existing mesh file or one of the "
            f"procedural scenes {', '.join(scenes.NAMES)}"
        )
    seed = 0 if args.seed is None else args.seed
    return scenes.from_mesh_file(path, seed=seed)


def _outputs(args: argparse.Namespace) -> tuple[Path, Path | None]:
    png = Path(args.output) if args.output else Path("out") / f"{Path(args.scene).stem}.png"
    if png.suffix.lower() != ".png":
        raise UsageError(f"-o {str(png)!r} must name a .png file")
    if args.no_exr:
        return png, None
    exr = Path(args.exr) if args.exr else png.with_suffix(".exr")
    if exr.suffix.lower() != ".exr":
        raise UsageError(f"--exr {str(exr)!r} must name a .exr file")
    return png, exr


def _render(args: argparse.Namespace) -> int:
    from izbshadow import ShadowRenderer
    from izbshadow.image_io import write_exr, write_png
    from izbshadow.settings import Settings

    options = {
        "spp": args.spp,
        "method": args.method,
        "light_resolution": args.light_resolution,
        "shadow_map_resolution": args.shadow_map_resolution,
        "pcf": args.pcf,
    }
    settings = Settings(**{k: v for k, v in options.items() if v is not None})
    png, exr = _outputs(args)
    ps = _load_scene(args)
    width, height = args.size
    with ShadowRenderer(width, height, backend=args.backend, settings=settings) as renderer:
        device = renderer.device_info
        for _ in range(args.warmup):
            renderer.render(ps.scene, ps.camera, ps.light, settings)
        result = renderer.render(ps.scene, ps.camera, ps.light, settings)
    write_png(png, result.color)
    meta = {
        "scene": {"name": ps.name, "params": ps.params},
        "camera": _describe(ps.camera),
        "light": {"type": type(ps.light).__name__, **_describe(ps.light)},
        "warmup": args.warmup,
        "device": {k: device[k] for k in ("backend", "gl_version", "renderer", "vendor")},
    }
    if exr is not None:
        write_exr(exr, result, meta)
    if args.warmup:
        runs = "render" if args.warmup == 1 else "renders"
        note = f"steady state: {args.warmup} untimed warm-up {runs} ran first"
    else:
        note = "first render: includes one-time setup such as shader compilation (see --warmup)"
    report = {
        **meta,
        "size": [width, height],
        "outputs": {"png": str(png), "exr": str(exr) if exr else None},
        "settings": result.settings.as_dict(),
        "clock": result.clock,
        "timings_note": note,
        "timings_ms": result.timings_ms,
        "counters": result.counters,
        "table1": result.table1,
    }
    if args.json:
        print(json.dumps(report, indent=2, default=_plain))
        return EXIT_OK
    params = ", ".join(f"{k}={_cell(v, 3)}" for k, v in ps.params.items())
    image = f"{width}x{height}, method={settings.method}, spp={settings.spp}"
    print(f"scene    {ps.name} ({params}), {ps.scene.triangle_count:,} triangles")
    print(f"image    {image}, light_resolution={result.settings.light_resolution}")
    print(f"device   {device['backend']}: {device['renderer']} (GL {device['gl_version']})")
    print(f"wrote    {png}" + (f"\nwrote    {exr}" if exr else ""))
    timings = dict(result.timings_ms)
    total = timings.pop("total", None)
    if "readback" in timings and total is not None:
        passes = sum(v for k, v in timings.items() if k != "readback")
        if abs(passes - total) <= 1e-6 * max(total, 1.0):
            timings["readback (not in total)"] = timings.pop("readback")
    if total is not None:
        timings["total"] = total
    _table(f"timings (ms; {CLOCKS.get(result.clock, result.clock)})", timings, note=note)
    _table("counters", result.counters)
    _table("table 1 (work per fragment and per pixel)", result.table1)
    return EXIT_OK


def _info(args: argparse.Namespace) -> int:
    from izbshadow import ShadowRenderer

    with ShadowRenderer(16, 16, backend=args.backend) as renderer:
        info = renderer.device_info
    if args.json:
        print(json.dumps(info, indent=2, default=_plain))
        return EXIT_OK
    nested = {k: v for k, v in info.items() if isinstance(v, dict)}
    _table("device", {k: v for k, v in info.items() if k not in nested}, leading=False)
    titles = {"extensions": "pipeline extensions", "limits": "limits"}
    for key, values in nested.items():
        _table(titles.get(key, key), values)
    return EXIT_OK


def _table(title: str, values: dict[str, Any], leading: bool = True, note: str = "") -> None:
    """Print ``title`` (and ``note``) and one aligned ``key  value`` line per entry."""
    print(("\n" if leading else "") + title + (f"\n  ({note})" if note else ""))
    width = max((len(k) for k in values), default=0)
    cells = {k: _cell(v) for k, v in values.items()}
    numeric = [cells[k] for k, v in values.items() if _is_number(v)]
    digits = max((len(c) for c in numeric), default=0)
    for key, value in values.items():
        cell = cells[key].rjust(digits) if _is_number(value) else cells[key]
        print(f"  {key:<{width}}  {cell}")


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _cell(value: Any, decimals: int = 3) -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return f"{value:,}"
    if isinstance(value, float):
        return f"{value:,.{decimals}f}"
    if isinstance(value, (tuple, list)):
        return "(" + ", ".join(_cell(v, decimals) for v in value) + ")"
    return str(value)


def _describe(obj: Any) -> dict[str, Any]:
    fields = getattr(obj, "__dataclass_fields__", {})
    return {name: _plain(getattr(obj, name)) for name in fields}


def _plain(value: Any) -> Any:
    """``value`` as JSON-ready data (also the ``default=`` of ``json.dumps``)."""
    if value is None or isinstance(value, (str, int, float, bool)):
        return value
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, (tuple, list, set)):
        return [_plain(v) for v in value]
    return str(value)
