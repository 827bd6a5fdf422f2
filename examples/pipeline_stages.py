"""One frame through the pipeline, pass by pass, as pictures (for docs/pipeline.md).

    python examples/pipeline_stages.py                 # writes docs/images/pipeline_stages.png
    python examples/pipeline_stages.py --scene hairball --size 480x270 --out /tmp/stages.png

Panels, in pass order: the G-buffer's camera-facing normals (pass 1); the pixels that face
the light and go into the IZB (passes 1-3); the length of every light texel's list, one tile
per cascade (pass 3, log scale: the divergence the light raster walks); the 1 spp visibility
mask (pass 5, exact ray tests); the 32 spp lit fraction (pass 5, 32-bit masks); and the final
shaded image (pass 6). Everything shown comes from one ``RenderResult`` and its
``extra["list_lengths"]`` (``Settings(statistics=True)``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import izbshadow as izb
from izbshadow import scenes

POOL = 8  # texels per heat-map cell side: a 2048² grid would be too fine to see


def tile_cascades(lengths: np.ndarray, pool: int = POOL) -> np.ndarray:
    """(F, R, R) list lengths to one (2R/pool, 2R/pool) image of the longest list in each
    pool x pool block, cascades 0-3 left to right, top to bottom, the light frustum's top up."""
    frusta, res, _ = lengths.shape
    cells = res // pool
    blocks = lengths[:, : cells * pool, : cells * pool].reshape(frusta, cells, pool, cells, pool)
    longest = blocks.max(axis=(2, 4))[:, ::-1, :].astype(np.float64)
    tiles = np.zeros((4, cells, cells))
    tiles[:frusta] = longest
    return np.block([[tiles[0], tiles[1]], [tiles[2], tiles[3]]])


def render_stages(name: str, width: int, height: int) -> dict[str, np.ndarray | dict]:
    ps = scenes.get(name)
    with izb.ShadowRenderer(width, height) as r:
        one = r.render(ps.scene, ps.camera, ps.light, izb.Settings(spp=1, statistics=True))
        many = r.render(ps.scene, ps.camera, ps.light, izb.Settings(spp=32))
    return {"one": one, "many": many, "stats": one.statistics}


def _masked(res: izb.RenderResult) -> np.ma.MaskedArray:
    return np.ma.masked_array(res.lit, mask=~res.valid)


def figure(stages: dict, title: str, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    grey = plt.get_cmap("gray").copy()
    grey.set_bad("#4a6fa5")  # not in the IZB: background, or facing away from the light

    one, many = stages["one"], stages["many"]
    normals = np.where(one.surface[..., None], one.normal * 0.5 + 0.5, 0.0)
    lengths = tile_cascades(one.extra["list_lengths"])
    frusta = stages["stats"]["frusta"]
    longest = ", ".join(str(f["max"]) for f in frusta)
    panels = [
        ("1 G-buffer: normals", np.clip(normals, 0, 1), {}),
        ("1-3 pixels in the IZB (face the light)", one.valid, {"cmap": "gray"}),
        (
            f"3 longest list per {POOL}x{POOL} light texels, cascades 0-3\n(longest per cascade: {longest})",
            np.ma.masked_equal(lengths, 0),
            {"cmap": "magma", "norm": LogNorm(1, max(lengths.max(), 2))},
        ),
        ("5 1 spp visibility (exact rays; blue: not in the IZB)", _masked(one), {"cmap": grey}),
        ("5 32 spp lit fraction", _masked(many), {"cmap": grey, "vmin": 0, "vmax": 1}),
        ("6 final shading (32 spp)", np.clip(many.color, 0, 1) ** (1 / 2.2), {}),
    ]
    fig, axes = plt.subplots(2, 3, figsize=(15, 6.6), layout="constrained")
    for ax, (label, image, style) in zip(axes.flat, panels, strict=True):
        shown = ax.imshow(image, interpolation="nearest", **style)
        if "norm" in style:
            fig.colorbar(shown, ax=ax, shrink=0.8, label="pixels in the list")
        ax.set_title(label, fontsize=10)
        ax.set_axis_off()
    fig.suptitle(title)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="sunset_city")
    parser.add_argument("--size", default="640x360", help="WIDTHxHEIGHT")
    parser.add_argument("--out", type=Path, default=Path("docs/images/pipeline_stages.png"))
    args = parser.parse_args(argv)
    width, height = (int(v) for v in args.size.lower().split("x"))
    stages = render_stages(args.scene, width, height)
    one = stages["one"]
    title = (
        f"{args.scene}, {width}x{height}, light grid {one.settings.light_resolution}², "
        f"{len(stages['stats']['frusta'])} cascades, {one.counters['izb_nodes']:,} IZB nodes"
    )
    figure(stages, title, args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
