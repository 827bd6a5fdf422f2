"""Side-by-side crops of the thin-shadow scenes: 1 spp IZB, 32 spp IZB, an 8192² PCF shadow map,
and the 32-ray Embree reference, as clay renders (ambient + N.L x lit fraction).

    python examples/shadow_crops.py                 # writes docs/images/shadow_crops.png
    python examples/shadow_crops.py --size 640x480 --out /tmp/crops.png --scenes wires

Rows are scenes (wires, grass, sunset_city by default); columns, left to right: IZB 1 spp,
IZB 32 spp, shadow map 8192² with 5x5 PCF, Embree 32 rays per pixel. Each crop is the
window with the most partly lit pixels, enlarged 3x without filtering so single pixels show.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import izbshadow as izb
from izbshadow import image_io, reference, scenes
from izbshadow.result import popcount32

CROP = 80
ZOOM = 3
GAP = 4


def clay(
    res: izb.RenderResult, lit: np.ndarray, light: izb.lights.Light, ambient: float = 0.15
) -> np.ndarray:
    """(H, W, 3) linear grey: ambient + (1 - ambient) * N.L * lit; background black."""
    if isinstance(light, izb.DirectionalLight):
        to_light = -np.asarray(light.direction)[None, None, :]
    else:
        to_light = np.asarray(light.position) - res.position.astype(np.float64)
        to_light /= np.linalg.norm(to_light, axis=-1, keepdims=True)
    ndl = np.clip(np.nansum(res.normal * to_light, axis=-1), 0, 1) * res.valid
    grey = np.where(res.surface, ambient + (1 - ambient) * ndl * lit, 0.0)
    return np.repeat(grey[..., None], 3, axis=-1).astype(np.float32)


def busiest_window(lit: np.ndarray, valid: np.ndarray, size: int) -> tuple[int, int]:
    """Top-left corner of the size x size window with the most partly lit valid pixels."""
    partial = ((lit > 0) & (lit < 1) & valid).astype(np.float64)
    table = np.pad(partial.cumsum(0).cumsum(1), ((1, 0), (1, 0)))
    h, w = lit.shape
    sums = table[size:, size:] - table[:-size, size:] - table[size:, :-size] + table[:-size, :-size]
    y, x = np.unravel_index(np.argmax(sums), sums.shape)
    return int(min(y, h - size)), int(min(x, w - size))


def crop(img: np.ndarray, y: int, x: int) -> np.ndarray:
    part = img[y : y + CROP, x : x + CROP]
    return np.repeat(np.repeat(part, ZOOM, axis=0), ZOOM, axis=1)


def scene_row(r: izb.ShadowRenderer, name: str) -> np.ndarray:
    ps = scenes.get(name)
    one = r.render(ps.scene, ps.camera, ps.light, izb.Settings(spp=1))
    many = r.render(ps.scene, ps.camera, ps.light, izb.Settings(spp=32))
    smap = r.render(
        ps.scene, ps.camera, ps.light, izb.Settings(method="shadow_map", shadow_map_resolution=8192, pcf=5)
    )
    truth = reference.visibility(ps.scene, many, ps.light)
    truth_lit = popcount32(truth).astype(np.float32) / 32
    y, x = busiest_window(many.lit, many.valid, CROP)
    columns = [
        clay(one, one.lit, ps.light),
        clay(many, many.lit, ps.light),
        clay(smap, smap.lit, ps.light),
        clay(many, truth_lit, ps.light),
    ]
    tiles = [crop(c, y, x) for c in columns]
    gap = np.ones((CROP * ZOOM, GAP, 3), np.float32)
    row = tiles[0]
    for tile in tiles[1:]:
        row = np.concatenate([row, gap, tile], axis=1)
    print(
        f"{name}: crop at ({x}, {y}); mean |lit - truth| in it: "
        f"1 spp {np.abs(one.lit - truth_lit)[y : y + CROP, x : x + CROP].mean():.4f}, "
        f"32 spp {np.abs(many.lit - truth_lit)[y : y + CROP, x : x + CROP].mean():.4f}, "
        f"shadow map {np.abs(smap.lit - truth_lit)[y : y + CROP, x : x + CROP].mean():.4f}"
    )
    return row


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--size", default="960x540")
    parser.add_argument("--scenes", default="wires,grass,sunset_city")
    parser.add_argument(
        "--out", default=str(Path(__file__).resolve().parents[1] / "docs/images/shadow_crops.png")
    )
    args = parser.parse_args(argv)
    width, height = (int(v) for v in args.size.lower().split("x"))
    with izb.ShadowRenderer(width, height) as r:
        rows = [scene_row(r, name) for name in args.scenes.split(",")]
    gap = np.ones((GAP, rows[0].shape[1], 3), np.float32)
    image = rows[0]
    for row in rows[1:]:
        image = np.concatenate([image, gap, row], axis=0)
    path = image_io.write_png(args.out, image)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
