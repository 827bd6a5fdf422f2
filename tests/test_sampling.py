"""No-GL tier: sample patterns and the edge-mask lookup table (paper section 4)."""

from __future__ import annotations

import numpy as np
import pytest

import izbshadow as izb
from izbshadow.sampling import (
    DEFAULT_LUT_RESOLUTION,
    build_edge_mask_table,
    default_pattern,
    diamond_angle,
    diamond_direction,
    table_error,
    validate_pattern,
)


@pytest.mark.parametrize("spp", [8, 16, 32])
def test_default_pattern_is_stratified(spp) -> None:
    p = default_pattern(spp).astype(np.float64) + 0.5
    assert p.shape == (spp, 2) and p.min() > 0 and p.max() < 1
    # One sample per column and per row of an spp x spp grid (N-rooks) ...
    assert len(set(np.floor(p[:, 0] * spp).astype(int))) == spp
    assert len(set(np.floor(p[:, 1] * spp).astype(int))) == spp
    # ... and per cell of every elementary partition (a (0, m, 2)-net).
    m = int(np.log2(spp))
    for k in range(m + 1):
        cols, rows = 2**k, 2 ** (m - k)
        cells = set(
            zip(np.floor(p[:, 0] * cols).astype(int), np.floor(p[:, 1] * rows).astype(int), strict=True)
        )
        assert len(cells) == spp, (cols, rows)


@pytest.mark.parametrize(
    ("pattern", "spp", "match"),
    [(np.zeros((16, 2)), 32, r"\(32, 2\)"), (np.full((8, 2), 0.6), 8, "within")],
    ids=["wrong count", "outside the pixel"],
)
def test_pattern_validation(pattern, spp, match) -> None:
    with pytest.raises(ValueError, match=match):
        validate_pattern(pattern, spp)


def test_settings_keep_a_chosen_pattern() -> None:
    s = izb.Settings(spp=8, sample_pattern=default_pattern(8) * 0.5)
    assert np.allclose(s.pattern, default_pattern(8) * 0.5)


def test_diamond_angle_round_trip() -> None:
    angles = np.linspace(0, 4, 4001)[:-1]
    d = diamond_direction(angles)
    assert np.allclose(np.abs(d).sum(axis=1), 1)
    assert np.allclose(diamond_angle(d[:, 0], d[:, 1]), angles)
    theta = np.linspace(-np.pi, np.pi, 1001)[:-1]
    order = np.argsort(np.mod(theta, 2 * np.pi))
    pseudo = diamond_angle(np.cos(theta), np.sin(theta))[order]
    assert np.all(np.diff(pseudo) > 0)  # monotone in the true angle


def test_table_matches_brute_force() -> None:
    pattern = default_pattern(32)
    table = build_edge_mask_table(pattern, (64, 48))
    angles, distances = table.resolution
    normal = diamond_direction((np.arange(angles) + 0.5) / angles * 4)
    dist = (np.arange(distances) + 0.5) / distances - 0.5
    inside = (normal @ pattern.astype(np.float64).T)[:, None, :] + dist[None, :, None] >= 0
    brute = (inside * (np.uint64(1) << np.arange(32, dtype=np.uint64))).sum(-1).astype(np.uint32)
    assert np.array_equal(table.masks, brute)


@pytest.mark.parametrize(
    ("line", "mask"),
    [
        ((1.0, 0.0, 0.6), 0xFFFFFFFF),  # line right of the pixel
        ((1.0, 0.0, -0.6), 0),  # line left of it
        ((0.0, 0.0, 1.0), 0xFFFFFFFF),  # degenerate: constant >= 0
        ((0.0, 0.0, -1.0), 0),
    ],
    ids=["right of the pixel", "left of the pixel", "degenerate, >= 0", "degenerate, < 0"],
)
def test_table_lookup_edge_cases(line, mask) -> None:
    table = build_edge_mask_table(default_pattern(32), (128, 128))
    assert table.lookup(*line)[()] == mask


def test_table_lookup_through_the_centre_is_half_the_samples() -> None:
    table = build_edge_mask_table(default_pattern(32), (128, 128))
    half = int(table.lookup(1.0, 0.0, 0.0)[()])  # x >= 0: the right half
    assert bin(half).count("1") == 16


def test_table_error_at_default_resolution(capsys) -> None:
    """At the default resolution at most 0.5 % of (line, sample) pairs are misclassified."""
    rates = {}
    for res in [(64, 64), (256, 256), DEFAULT_LUT_RESOLUTION]:
        rates[res] = table_error(build_edge_mask_table(default_pattern(32), res), lines=100_000)
    with capsys.disabled():
        print(
            "\nedge-mask table error (random lines crossing the pixel): "
            + ", ".join(f"{a}x{d}: {r * 100:.3f} %" for (a, d), r in rates.items())
        )
    assert rates[DEFAULT_LUT_RESOLUTION] <= 0.005
    assert rates[(64, 64)] > rates[(256, 256)] > rates[DEFAULT_LUT_RESOLUTION]  # converges
