"""How far can 4 cascades cut the longest list? A search over where they split.

The issue asks 4 cascades to cut the sunset city's longest list at least 4x against one
frustum. The default splits are logarithmic (paper 6.4); this benchmark searches every split
placement on a grid of log-scale fractions (``Settings.cascade_splits``), then refines the best
one a finer step at a time, each candidate a real frame on this device. The longest list does
not depend on the device, only on the samples and the grids, so the answer holds on a GPU too.
At 1920x1080: the sunset city at its default 4-degree sun and at 0.5 degrees, and the terrain.
Writes bench/results/cascade_splits.json and the "cascade_splits" section of docs/benchmarks.md.

    python bench/cascade_splits.py
    python bench/cascade_splits.py --size 320x180 --grid 4 --refine 0 --no-docs     # quick look
"""

from __future__ import annotations

import itertools
import sys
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
    republish,
    update_docs_section,
)

import izbshadow as izb
from izbshadow import scenes

CASCADES = 4
DEFAULT = (0.25, 0.5, 0.75)  # the even logarithmic splits


def cases() -> list[tuple[str, scenes.ProceduralScene]]:
    return [
        ("sunset_city at 4°", scenes.sunset_city()),
        ("sunset_city at 0.5°", scenes.sunset_city(sun_elevation=0.5)),
        ("terrain", scenes.get("terrain")),
    ]


class Search:
    """Longest list (and tests, the tie-break) of one frame per split placement, cached."""

    def __init__(self, renderer: izb.ShadowRenderer, ps: scenes.ProceduralScene, spp: int) -> None:
        self.renderer, self.ps, self.spp = renderer, ps, spp
        self.seen: dict[tuple, tuple[int, int]] = {}

    def score(self, fractions: tuple[float, ...] | None, cascades: int = CASCADES) -> tuple[int, int]:
        key = (cascades, fractions)
        if key not in self.seen:
            settings = izb.Settings(spp=self.spp, cascades=cascades, cascade_splits=fractions)
            res = self.renderer.render(self.ps.scene, self.ps.camera, self.ps.light, settings)
            self.seen[key] = (res.counters["max_list_length"], res.counters["visibility_tests"])
        return self.seen[key]

    def best(self, grid: int, refine: int) -> tuple[tuple[float, ...], tuple[int, int]]:
        """Every placement on a 1/grid lattice, then coordinate steps of 1/(4 grid) from the
        best, ``refine`` sweeps at most."""
        lattice = [k / grid for k in range(1, grid)]
        candidates = [DEFAULT, *itertools.combinations(lattice, CASCADES - 1)]
        best = min(candidates, key=self.score)
        step = 1.0 / (4 * grid)
        for _ in range(refine):
            improved = False
            for i, delta in itertools.product(range(CASCADES - 1), (-3, -2, -1, 1, 2, 3)):
                trial = list(best)
                trial[i] = round(trial[i] + delta * step, 6)
                bounds = [0.0, *trial, 1.0]
                if not all(a < b for a, b in itertools.pairwise(bounds)):
                    continue
                if self.score(tuple(trial)) < self.score(best):
                    best, improved = tuple(trial), True
            if not improved:
                break
        return best, self.score(best)


def write_docs(payload: dict) -> None:
    rows = payload["rows"]
    width, height = payload["size"]
    table = markdown_table(
        [
            "case",
            "spp",
            "1 frustum: longest list",
            "4, log splits: longest (cut)",
            "4, best splits found",
            "longest (cut)",
            "frames rendered",
            "frame ms, log → best",
        ],
        [
            [
                x["case"],
                x["spp"],
                x["one"],
                f"{x['log']} ({x['one'] / x['log']:.2f}×)",
                ", ".join(f"{v:g}" for v in x["best_splits"]),
                f"{x['best']} ({x['one'] / x['best']:.2f}×)",
                x["frames"],
                f"{x['log_ms']:,.0f} → {x['best_ms']:,.0f}",
            ]
            for x in rows
        ],
    )
    update_docs_section(
        "cascade_splits",
        (
            f"## Where 4 cascades split: a search, {width}×{height}\n\n{device_line(payload['device'])}\n"
            f"Command: `{payload['command']}`. Every placement of the three splits on a 1/"
            f"{payload['grid']} lattice of log-scale fractions (`Settings.cascade_splits`; a split at "
            "t lies at eye depth near · (far / near)^t, the default is 0.25, 0.5, 0.75), then steps of "
            f"1/{4 * payload['grid']} from the best while the longest list shortens (ties: fewer "
            "visibility tests). Each candidate is one real frame; the longest list depends on the "
            "samples and the grids, not the device. Frame times are medians of "
            f"{payload['repeats']} frames.\n\n{table}\n"
        ),
    )


def main(argv: list[str] | None = None) -> int:
    parser = bench_parser(__doc__, repeats=2, quick=("--grid", "3", "--refine", "0", "--spps", "1"))
    parser.add_argument("--grid", type=int, default=8, help="lattice of split fractions, 1/GRID")
    parser.add_argument("--refine", type=int, default=3, help="refinement sweeps at most")
    parser.add_argument("--spps", default="1,32", help="comma-separated samples per pixel")
    args = parser.parse_args(argv)
    if args.docs_only:
        return republish("cascade_splits", None, write_docs)
    width, height = parse_size(args.size)
    rows = []
    with izb.ShadowRenderer(width, height) as r:
        device = device_summary(r.device_info)
        for label, ps in cases():
            for spp in (int(s) for s in args.spps.split(",")):
                search = Search(r, ps, spp)
                one, log = search.score(None, cascades=1)[0], search.score(DEFAULT)[0]
                splits, (best, _) = search.best(args.grid, args.refine)
                times = {}
                for name, fractions in (("log", DEFAULT), ("best", splits)):
                    settings = izb.Settings(spp=spp, cascades=CASCADES, cascade_splits=fractions)
                    times[name] = measure(r, ps, settings, args.repeats)[0]["total"]
                rows.append(
                    {
                        "case": label,
                        "spp": spp,
                        "one": one,
                        "log": log,
                        "best": best,
                        "best_splits": list(splits),
                        "frames": len(search.seen),
                        "log_ms": times["log"],
                        "best_ms": times["best"],
                    }
                )
                print(
                    f"{label:20s} {spp:2d} spp: one {one}, log {log} ({one / log:.2f}x), best {best} "
                    f"({one / best:.2f}x) at {splits} after {len(search.seen)} frames",
                    flush=True,
                )
    payload = make_payload(
        "cascade_splits",
        argv,
        device,
        size=[width, height],
        repeats=args.repeats,
        grid=args.grid,
        refine=args.refine,
        rows=rows,
    )
    return publish("cascade_splits", payload, args.no_docs, None, write_docs)


if __name__ == "__main__":
    raise SystemExit(main())
