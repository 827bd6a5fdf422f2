"""Seeded value noise and fractal sums of it, vectorised over any number of points."""

from __future__ import annotations

import numpy as np

_PERIOD = 256


def _fade(t: np.ndarray) -> np.ndarray:
    faded: np.ndarray = t * t * t * (t * (t * 6.0 - 15.0) + 10.0)
    return faded


def value_noise(lattice: np.ndarray, x: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Smooth noise in [0, 1] from a periodic random ``lattice`` (P, P), sampled at (x, z)."""
    period = lattice.shape[0]
    xf, zf = np.floor(x), np.floor(z)
    tx, tz = _fade(x - xf), _fade(z - zf)
    i0 = xf.astype(np.int64) % period
    j0 = zf.astype(np.int64) % period
    i1, j1 = (i0 + 1) % period, (j0 + 1) % period
    a = lattice[i0, j0] + tx * (lattice[i1, j0] - lattice[i0, j0])
    b = lattice[i0, j1] + tx * (lattice[i1, j1] - lattice[i0, j1])
    noise: np.ndarray = a + tz * (b - a)
    return noise


def fbm(
    rng: np.random.Generator,
    x: np.ndarray,
    z: np.ndarray,
    octaves: int = 6,
    frequency: float = 1.0,
    gain: float = 0.5,
    ridged: bool = False,
) -> np.ndarray:
    """Fractal sum of ``octaves`` value-noise layers, normalised to about [0, 1].

    ``ridged`` folds each layer (1 - |2n - 1|) and weights it by the previous one,
    which gives sharp mountain crests.
    """
    total = np.zeros(np.broadcast(x, z).shape)
    norm, amp, weight = 0.0, 1.0, np.ones_like(total)
    for octave in range(octaves):
        lattice = rng.random((_PERIOD, _PERIOD))
        ox, oz = rng.uniform(0.0, _PERIOD, 2)
        f = frequency * 2.0**octave
        # Rotate each octave a little so lattice axes do not line up across octaves.
        ang = 0.5 + 0.7 * octave
        ca, sa = np.cos(ang), np.sin(ang)
        n = value_noise(lattice, f * (ca * x - sa * z) + ox, f * (sa * x + ca * z) + oz)
        if ridged:
            n = (1.0 - np.abs(2.0 * n - 1.0)) ** 2
            n = n * weight
            weight = np.clip(n * 1.6, 0.0, 1.0)
        total += amp * n
        norm += amp
        amp *= gain
    return total / norm
