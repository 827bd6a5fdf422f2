"""List-length statistics per light frustum: the divergence the paper fights (3.1, 6.4).

A fragment walks its texel's whole list, so long lists next to short ones leave GPU lanes
waiting. These numbers come from the per-texel list lengths the build pass counted.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def list_statistics(lengths: np.ndarray, izb_nodes: int, valid_pixels: int) -> dict[str, Any]:
    """Statistics of the per-texel list lengths of each frustum.

    Parameters
    ----------
    lengths : (F, R, R) uint32
        List length per texel per frustum, as built (before node removal).

    Returns a dict: ``frusta`` (one entry per frustum: ``texels_used``, ``mean``, ``max``,
    ``std``, over non-empty lists, and ``histogram``: counts of lists with length in
    [2^k, 2^(k+1)) for k = 0, 1, ...), ``nodes_per_pixel`` (IZB nodes per valid pixel).
    """
    frusta = []
    for grid in np.asarray(lengths):
        used = grid[grid > 0].astype(np.int64)
        if used.size == 0:
            frusta.append(
                {
                    "texels_used": 0,
                    "mean": 0.0,
                    "max": 0,
                    "std": 0.0,
                    "histogram": {"edges": [1], "counts": []},
                }
            )
            continue
        top = int(used.max())
        edges = [1 << k for k in range(int(np.log2(top)) + 2)]
        counts, _ = np.histogram(used, bins=edges)
        frusta.append(
            {
                "texels_used": int(used.size),
                "mean": float(used.mean()),
                "max": top,
                "std": float(used.std()),
                "histogram": {"edges": edges, "counts": counts.tolist()},
            }
        )
    return {"frusta": frusta, "nodes_per_pixel": izb_nodes / valid_pixels if valid_pixels else 0.0}
