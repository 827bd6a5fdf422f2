"""Sub-pixel sample patterns and the edge-mask lookup table (paper section 4, Figure 3).

A sample offset is in pixel units, x to the right and y down, within [-0.5, 0.5]^2. Sample i
of a pixel lies where the eye ray through the offset meets the pixel's tangent plane.

The frustum test turns each occluder plane into a *line in offset space*: a sample at offset
o is on the plane's shadowed side when ``a*o.x + b*o.y + c >= 0``. Because the map from
offsets to the tangent plane is projective, this is exact, not a linearisation. The table
maps a line to the bitmask of samples on its shadowed side. Lines are parameterised by the
diamond angle of their normal (a cheap, monotone stand-in for atan2) and the L1-normalised
distance ``c / (|a| + |b|)``, which lies in [-0.5, 0.5] for every line that crosses the pixel.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from izbshadow.errors import IzbValueError

SUPPORTED_SPP = (1, 8, 16, 32)
# (normal angles, distances), 4 MB: fine enough that the table rarely misclassifies a sample
# (table_error measures it; docs/pipeline.md has the figure).
DEFAULT_LUT_RESOLUTION = (1024, 1024)


def _radical_inverse_base2(i: np.ndarray, bits: int) -> np.ndarray:
    out = np.zeros(i.shape, np.float64)
    scale = 0.5
    for b in range(bits):
        out += ((i >> b) & 1) * scale
        scale /= 2
    return out


def default_pattern(spp: int) -> np.ndarray:
    """The default (spp, 2) float32 offsets: a digitally shifted 2-D Hammersley net.

    For spp = 2^m every column, every row and every elementary interval of area 1/spp holds
    exactly one sample (a (0, m, 2)-net): stratified in x, in y and jointly. The fixed digital
    shift breaks the lattice's alignment with the pixel axes.
    """
    if spp == 1:
        return np.zeros((1, 2), np.float32)
    if spp not in SUPPORTED_SPP:
        raise IzbValueError(f"spp must be one of {SUPPORTED_SPP}, got {spp}")
    bits = int(np.log2(spp))
    i = np.arange(spp)
    x = (i + 0.5) / spp
    shift = 0b10110 & (spp - 1)
    y = _radical_inverse_base2(i ^ shift, bits) + 0.5 / spp
    offsets: np.ndarray = (np.stack([x, y], axis=1) - 0.5).astype(np.float32)
    return offsets


def validate_pattern(pattern: object, spp: int) -> np.ndarray:
    """(spp, 2) float32 offsets from a user pattern, or a clear error."""
    arr = np.asarray(pattern, dtype=np.float64)
    if arr.shape != (spp, 2):
        raise IzbValueError(f"sample_pattern must have shape ({spp}, 2) for spp={spp}, got {arr.shape}")
    if not np.all(np.isfinite(arr)) or np.abs(arr).max() > 0.5:
        raise IzbValueError("sample_pattern offsets must be finite and within [-0.5, 0.5] pixels")
    return arr.astype(np.float32)


def diamond_angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Monotone pseudo-angle of direction (a, b) in [0, 4), like atan2 mapped to 4 quadrants.

    Same formula as ``diamond_angle`` in glsl/common/edge_masks.glsl.
    """
    a = np.asarray(a, np.float64)
    b = np.asarray(b, np.float64)
    l1 = np.abs(a) + np.abs(b)
    t = np.divide(b, l1, out=np.zeros_like(l1), where=l1 > 0)
    angle: np.ndarray = np.where(a >= 0, np.where(b >= 0, t, 4 + t), 2 - t) % 4
    return angle


def diamond_direction(angle: np.ndarray) -> np.ndarray:
    """Inverse of :func:`diamond_angle`: (..., 2) directions with |x| + |y| = 1."""
    p = np.asarray(angle, np.float64) % 4
    # Piecewise: [0,1): (1-p, p); [1,2): (1-p, 2-p); [2,3): (p-3, 2-p); [3,4): (p-3, p-4)
    x = np.where(p < 2, 1 - p, p - 3)
    y = np.where(p < 1, p, np.where(p < 2, 2 - p, np.where(p < 3, 2 - p, p - 4)))
    return np.stack([x, y], axis=-1)


@dataclass(frozen=True)
class EdgeMaskTable:
    """The edge-mask lookup table: ``masks[angle_bin, distance_bin]`` -> uint32 sample mask.

    Attributes
    ----------
    masks : (angles, distances) uint32
        Bit i set = sample i is on the line's shadowed side at the bin's centre line.
    pattern : (spp, 2) float32
        The sample offsets the table was built for.
    """

    masks: np.ndarray
    pattern: np.ndarray

    @property
    def resolution(self) -> tuple[int, int]:
        return int(self.masks.shape[0]), int(self.masks.shape[1])

    @property
    def full_mask(self) -> int:
        return (1 << len(self.pattern)) - 1

    def lookup(self, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
        """Masks of samples with ``a*x + b*y + c >= 0`` (the GLSL lookup, vectorised)."""
        a, b, c = (np.asarray(v, np.float64) for v in (a, b, c))
        angles, distances = self.resolution
        l1 = np.abs(a) + np.abs(b)
        safe = np.where(l1 > 0, l1, 1.0)
        dist = c / safe
        ia = np.floor(diamond_angle(a, b) / 4 * angles).astype(np.int64) % angles
        idist = np.clip(np.floor((dist + 0.5) * distances).astype(np.int64), 0, distances - 1)
        out = self.masks[ia, idist]
        full = np.uint32(self.full_mask)
        out = np.where(dist >= 0.5, full, np.where(dist <= -0.5, np.uint32(0), out))
        masks: np.ndarray = np.where(l1 > 0, out, np.where(c >= 0, full, np.uint32(0))).astype(np.uint32)
        return masks


def build_edge_mask_table(
    pattern: np.ndarray, resolution: tuple[int, int] = DEFAULT_LUT_RESOLUTION
) -> EdgeMaskTable:
    """Evaluate every bin's centre line against the sample offsets.

    Sample i is in distance bin d's mask once ``dist_d >= -n . o_i``: per angle, each sample
    switches on at one bin, so the masks are a running OR along the distance axis.
    """
    angles, distances = resolution
    pattern = np.asarray(pattern, np.float32)
    spp = len(pattern)
    normal = diamond_direction((np.arange(angles) + 0.5) / angles * 4)  # (A, 2)
    dist = (np.arange(distances) + 0.5) / distances - 0.5  # (D,)
    threshold = -(normal @ pattern.astype(np.float64).T)  # (A, spp)
    first_bin = np.searchsorted(dist, threshold, side="left")  # (A, spp)
    onset = np.zeros((angles, distances + 1), np.uint32)
    bits = (np.uint32(1) << np.arange(spp, dtype=np.uint32))[None, :].repeat(angles, 0)
    np.bitwise_or.at(onset, (np.arange(angles)[:, None].repeat(spp, 1), first_bin), bits)
    masks = np.bitwise_or.accumulate(onset[:, :distances], axis=1).astype(np.uint32)
    return EdgeMaskTable(masks=masks, pattern=pattern)


def table_error(table: EdgeMaskTable, lines: int = 200_000, seed: int = 0) -> float:
    """Fraction of (line, sample) pairs the table misclassifies, over random lines that cross
    the pixel (uniform normal angle, uniform L1 distance in [-0.5, 0.5])."""
    rng = np.random.default_rng(seed)
    theta = rng.uniform(0, 2 * np.pi, lines)
    a, b = np.cos(theta), np.sin(theta)
    c = rng.uniform(-0.5, 0.5, lines) * (np.abs(a) + np.abs(b))
    got = table.lookup(a, b, c)
    pattern = table.pattern.astype(np.float64)
    exact = a[:, None] * pattern[:, 0] + b[:, None] * pattern[:, 1] + c[:, None] >= 0
    bits = (got[:, None] >> np.arange(len(pattern), dtype=np.uint32)) & 1
    return float((bits.astype(bool) != exact).mean())
