"""Scale: 100 k to 3 M+ triangles at 1920x1080, checked against Embree, with the memory it takes.

The hairball at 100 k, the terrain at 1 M and the tentacles at 100 k, 1 M, 3.2 M and 12.5 M
triangles (past one storage block of face normals on llvmpipe, so the G-buffer draws in chunks),
each at 1 spp and 32 spp with the default settings (4 cascades of 2048² at 1080p). For every case: the
time to build the scene (numpy) and to upload it, the frame time and the light raster's share,
the agreement with Embree shadow rays from the very sample points, the GPU memory by owner
(`ShadowRenderer.memory_bytes()`) and the process's peak resident memory. Writes
bench/results/scale.json, bench/results/scale.png and the "scale" section of docs/benchmarks.md.

    python bench/scale.py
    python bench/scale.py --size 320x180 --cases tentacles:20000 --repeats 1 --no-docs
"""

from __future__ import annotations

import resource
import sys
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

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
from izbshadow import reference, scenes
from izbshadow.errors import IzbOverflowWarning
from izbshadow.settings import auto_light_resolution

CASES = (
    "hairball:100000,terrain:1000000,tentacles:100000,tentacles:1000000,tentacles:3200000,tentacles:12500000"
)
MIB = 1024 * 1024


def peak_rss_mib() -> float:
    """The process's peak resident memory so far (Linux reports KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def run_case(size: tuple[int, int], name: str, triangles: int, repeats: int) -> tuple[dict, dict]:
    """One scene in a renderer of its own, so its memory figures are its own; the row and the
    device it ran on."""
    with izb.ShadowRenderer(*size) as r:
        return measure_case(r, name, triangles, repeats), device_summary(r.device_info)


def measure_case(r: izb.ShadowRenderer, name: str, triangles: int, repeats: int) -> dict:
    start = time.perf_counter()
    ps = scenes.get(name, triangles=triangles)
    build_s = time.perf_counter() - start
    row: dict = {"scene": name, "triangles": ps.scene.triangle_count, "build_s": build_s}
    embree = reference.EmbreeScene(ps.scene)
    row["embree_build_s"] = embree.build_seconds
    for spp in (1, 32):
        settings = izb.Settings(spp=spp)
        start = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", IzbOverflowWarning)
            r.render(ps.scene, ps.camera, ps.light, settings)  # uploads the scene the first time
        first_ms = (time.perf_counter() - start) * 1e3
        times, res = measure(r, ps, settings, repeats)
        # The same frames with every frustum drawing the whole scene: what the cull gains.
        whole_times, whole = measure(r, ps, settings.replace(frustum_culling=False), repeats)
        truth = reference.visibility(ps.scene, res, ps.light, embree=embree)
        row[f"spp{spp}"] = {
            "first_frame_ms": first_ms,
            "ms": times["total"],
            "light_raster_ms": times.get("light_raster", 0.0),
            "agreement": reference.agreement(res.visibility, truth, res.valid, spp),
            "valid_pixels": int(res.valid.sum()),
            "light_fragments": res.counters["light_fragments"],
            "visibility_tests": res.counters["visibility_tests"],
            "max_list_length": res.counters["max_list_length"],
            "overflow": res.counters["overflow"],
            "memory_bytes": r.memory_bytes(),
            "light_triangles": res.counters["light_triangles"],
            "unculled_light_triangles": whole.counters["light_triangles"],
            "unculled_ms": whole_times["total"],
            "unculled_light_raster_ms": whole_times.get("light_raster", 0.0),
            "cull_mask_same": bool((whole.visibility == res.visibility).all()),
        }
    row["peak_rss_mib"] = peak_rss_mib()
    return row


def _cull_cell(d: dict) -> str:
    """'SHARE× (+GAIN %)': the share of triangles the cull kept, and the frame's gain."""
    if "light_triangles" not in d:
        return "—"
    share = d["light_triangles"] / max(d["unculled_light_triangles"], 1)
    gain = (d["unculled_ms"] / d["ms"] - 1) * 100
    return f"{share:.2f}× ({gain:+.0f} %)" + ("" if d["cull_mask_same"] else " ✗")


def write_docs(payload: dict) -> None:
    rows = []
    for r in payload["rows"]:
        one, many = r["spp1"], r["spp32"]
        mem = many["memory_bytes"]
        rows.append(
            [
                r["scene"],
                r["triangles"],
                f"{r['build_s']:.1f}",
                f"{one['ms']:,.0f} ({one['light_raster_ms'] / one['ms'] * 100:.0f} %)",
                f"{one['agreement'] * 100:.3f}",
                f"{many['ms']:,.0f} ({many['light_raster_ms'] / many['ms'] * 100:.0f} %)",
                f"{many['agreement'] * 100:.3f}",
                _cull_cell(one) + " / " + _cull_cell(many),
                f"{mem['scenes'] / MIB:,.0f}",
                f"{mem['total'] / MIB:,.0f}",
                f"{r['peak_rss_mib'] / 1024:.1f}",
            ]
        )
    table = markdown_table(
        [
            "scene",
            "triangles",
            "build s",
            "1 spp ms (raster share)",
            "1 spp agree %",
            "32 spp ms (raster share)",
            "32 spp agree %",
            "triangle cull, 1 / 32 spp: drawn (frame gain)",
            "scene GPU MiB",
            "GPU MiB, all",
            "peak RSS GiB",
        ],
        rows,
    )
    width, height = payload["size"]
    grid = auto_light_resolution(width, height)  # the default light grid at this size
    body = (
        f"## Scale: 100 k to 3 M+ triangles, {width}×{height}\n\n{device_line(payload['device'])}\n"
        f"Command: `{payload['command']}`. Default settings (4 cascades of {grid}²), median of "
        f"{payload['repeats']} frames after one untimed frame (scene upload, shader compiles). *build s*: "
        "making the procedural scene in numpy. Agreement: the fraction of valid (pixel, sample) "
        "pairs whose bit matches an Embree shadow ray from the very same sample point (at 32 spp "
        "approximate insertion, whose few leaks `bench/spp32.py` measures). GPU memory is "
        "`ShadowRenderer.memory_bytes()` at 32 spp, each scene in a renderer of its own: the "
        "scene's buffers, then everything the renderer holds (screen targets, light grids, the "
        "scene). Peak RSS is the whole process so far, Embree's BVH included. *Triangle cull*: "
        "the triangles the light raster drew over all frusta, as a share of drawing the whole "
        "scene per frustum (`Settings.frustum_culling=False`), and the frame time without the "
        "cull ÷ with it − 1, both in the same run (✗: the masks differed).\n\n"
        f"{table}\n\n![scale](../bench/results/scale.png)\n"
    )
    update_docs_section("scale", body)


def plot(payload: dict) -> Path:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    names = list(dict.fromkeys(r["scene"] for r in payload["rows"]))
    for spp, marker, line in ((1, "o", "-"), (32, "s", "--")):
        for i, name in enumerate(names):
            pts = sorted(
                (r["triangles"] / 1e6, r[f"spp{spp}"]["ms"]) for r in payload["rows"] if r["scene"] == name
            )
            ax.plot(
                *zip(*pts, strict=True),
                marker=marker,
                linestyle=line,
                color=f"C{i}",
                label=f"{name}, {spp} spp",
            )
    ax.set_xscale("log")
    ax.set_xlabel("million triangles")
    ax.set_ylabel("ms per frame")
    ax.legend(fontsize=8)
    ax.set_title(f"Frame time vs triangles, {payload['device']['renderer']}")
    return save_figure(plt, fig, "scale")


def parse_cases(text: str) -> list[tuple[str, int]]:
    cases = []
    for item in text.split(","):
        name, _, count = item.partition(":")
        cases.append((name, int(count) if count else 100_000))
    return cases


def main(argv: list[str] | None = None) -> int:
    parser = bench_parser(__doc__, repeats=2, quick=("--cases", "tentacles:5000"))
    parser.add_argument("--cases", default=CASES, help="comma-separated scene:triangles")
    args = parser.parse_args(argv)
    if args.docs_only:
        return republish("scale", plot, write_docs)
    size = parse_size(args.size)
    rows, device = [], {}
    for name, triangles in parse_cases(args.cases):
        row, device = run_case(size, name, triangles, args.repeats)
        rows.append(row)
        one, many = row["spp1"], row["spp32"]
        print(
            f"{name:10s} {row['triangles']:>10,} tris  build {row['build_s']:5.1f} s  "
            f"1 spp {one['ms']:7.0f} ms ({one['agreement'] * 100:.3f} %)  "
            f"32 spp {many['ms']:7.0f} ms ({many['agreement'] * 100:.3f} %)  "
            f"GPU {many['memory_bytes']['total'] / MIB:,.0f} MiB  RSS {row['peak_rss_mib']:,.0f} MiB",
            flush=True,
        )
    payload = make_payload("scale", argv, device, size=list(size), repeats=args.repeats, rows=rows)
    return publish("scale", payload, args.no_docs, plot, write_docs)


if __name__ == "__main__":
    raise SystemExit(main())
