"""Procedural shadow-test scenes: a sphere, sub-pixel wires, a hairball and a bed of tentacles
over a ground plane.

Each builder takes a triangle budget, which it meets to within a few percent by
sizing the objects first and letting the ground grid take the remainder. The
outdoor scenes (grass, city, terrain) are in :mod:`izbshadow.scenes.outdoor`.
"""

from __future__ import annotations

import numpy as np

from izbshadow.scenes._base import ProceduralScene, check_seed, check_triangles, orbit_camera, sun
from izbshadow.scenes._geometry import (
    MeshBuilder,
    boxes,
    ground_grid,
    jitter_colors,
    sphere_lat_for,
    tubes,
    uv_sphere,
)

GROUND_GREY = np.array([0.42, 0.42, 0.40])


def checker_ground(
    builder: MeshBuilder,
    rng: np.random.Generator,
    center: tuple[float, float, float],
    half: float,
    target: int,
    cell: float,
    base: object = GROUND_GREY,
    contrast: float = 0.12,
) -> None:
    """Add a ground grid of about ``target`` triangles with a faint checker of ``cell`` units."""
    verts, faces = ground_grid(center, half, target)
    # Snap the checker to the grid lines so no cell boundary cuts through a quad.
    spacing = 2 * half / max(1, round(np.sqrt(len(faces) / 2)))
    cell = spacing * max(1, round(cell / spacing))
    cen = verts[faces].mean(axis=1) - np.array([center[0] - half, 0.0, center[2] - half])
    check = (np.floor(cen[:, 0] / cell) + np.floor(cen[:, 2] / cell)) % 2
    cols = jitter_colors(rng, base, len(faces), 0.03) * (1.0 - contrast * check)[:, None]
    builder.add(verts, faces, cols)


def ground_sphere(triangles: int = 20_000, seed: int = 0) -> ProceduralScene:
    """A UV sphere hovering over a checkered ground plane, lit from above at an angle."""
    triangles = check_triangles(triangles, "ground_sphere")
    seed = check_seed(seed, "ground_sphere")
    rng = np.random.default_rng(seed)
    radius = 3.0
    center = np.array([0.0, 4.2, 0.0]) + np.append(rng.uniform(-0.3, 0.3, 1), [0.0, 0.0])
    n_lat = sphere_lat_for(int(0.7 * triangles))
    s_verts, s_faces = uv_sphere(center, radius, n_lat, 2 * n_lat)
    hue = np.array([0.70, 0.12, 0.08]) * rng.uniform(0.85, 1.0)
    b = MeshBuilder()
    b.add(s_verts, s_faces, jitter_colors(rng, hue, len(s_faces), 0.05))
    checker_ground(b, rng, (0.0, 0.0, 0.0), 14.0, triangles - b.triangle_count, cell=2.0)
    light = sun(52.0, 35.0)
    camera = orbit_camera((1.5, 1.8, 1.2), 21.0, 140.0, 28.0, fov_y=50.0)
    return ProceduralScene(
        b.build("ground_sphere"), camera, light, "ground_sphere", {"triangles": triangles, "seed": seed}
    )


def wires(triangles: int = 20_000, seed: int = 0) -> ProceduralScene:
    """Hundreds of sagging sub-pixel wires strung between four gantries over a ground plane."""
    triangles = check_triangles(triangles, "wires")
    seed = check_seed(seed, "wires")
    rng = np.random.default_rng(seed)
    gantry_x = np.linspace(-15.0, 15.0, 4)
    n_span = len(gantry_x) - 1
    post_z, beam_y = 6.4, np.array([6.0, 4.6])
    # Gantries: two posts and two cross beams each.
    post = 0.16
    pmin = np.array([[x - post, 0.0, s * post_z - post] for x in gantry_x for s in (-1, 1)])
    pmax = pmin + np.array([2 * post, beam_y[0] + 0.25, 2 * post])
    bmin = np.array([[x - 0.1, y - 0.1, -post_z] for x in gantry_x for y in beam_y])
    bmax = bmin + np.array([0.2, 0.2, 2 * post_z])
    g_verts, g_faces, _ = boxes(np.concatenate([pmin, bmin]), np.concatenate([pmax, bmax]))
    b = MeshBuilder()
    b.add(g_verts, g_faces, jitter_colors(rng, (0.33, 0.20, 0.10), len(g_faces), 0.08))

    sides = 3
    per_nk = 2 * sides * n_span  # triangles per wire per segment-per-span
    budget = max(per_nk * 2, int(0.95 * triangles) - b.triangle_count)
    nk = budget / per_nk
    n_wire = max(2, round(np.sqrt(nk / 2.0)))
    k = max(2, round(nk / n_wire))
    level = rng.integers(0, 2, n_wire)
    z = rng.uniform(-post_z + 0.5, post_z - 0.5, n_wire)
    sag = rng.uniform(0.25, 1.1, (n_wire, n_span))
    u = np.linspace(0.0, 1.0, n_span * k + 1)  # along the whole line
    span = np.minimum((u * n_span).astype(np.int64), n_span - 1)
    s = u * n_span - span
    y = beam_y[level][:, None] - 0.1 - sag[:, span] * 4.0 * s * (1.0 - s)
    x = np.broadcast_to(gantry_x[0] + u * (gantry_x[-1] - gantry_x[0]), y.shape)
    paths = np.stack([x, y, np.broadcast_to(z[:, None], y.shape)], -1)
    w_verts, w_faces = tubes(paths, 0.008, sides)
    tint = np.where(rng.random(n_wire) < 0.3, 0.0, 1.0)[:, None]
    wire_col = tint * [0.06, 0.06, 0.07] + (1 - tint) * np.array([0.55, 0.27, 0.10])
    b.add(w_verts, w_faces, np.repeat(wire_col, len(w_faces) // n_wire, axis=0))

    checker_ground(
        b, rng, (0.0, 0.0, 0.0), 20.0, triangles - b.triangle_count, cell=2.5, base=(0.36, 0.40, 0.30)
    )
    light = sun(50.0, 70.0)
    camera = orbit_camera((0.0, 2.2, 2.5), 23.0, 215.0, 32.0, fov_y=50.0)
    return ProceduralScene(b.build("wires"), camera, light, "wires", {"triangles": triangles, "seed": seed})


def _strands(rng: np.random.Generator, n: int, points: int, radius: float) -> np.ndarray:
    """``n`` smooth random curves (n, points, 3) wandering inside a ball of ``radius``."""
    t = np.linspace(0.0, 1.0, points)
    start = rng.normal(0.0, 0.35 * radius, (n, 3))
    p = np.broadcast_to(start[:, None, :], (n, points, 3)).copy()
    for m in range(1, 4):
        amp = rng.normal(0.0, 0.9 * radius / m, (n, 1, 3))
        freq = rng.uniform(0.4, 1.2, (n, 1, 1)) * m
        phase = rng.uniform(0.0, 2 * np.pi, (n, 1, 3))
        p += amp * np.sin(2 * np.pi * freq * t[None, :, None] + phase)
    r = np.linalg.norm(p, axis=-1, keepdims=True)
    curves: np.ndarray = p * (radius * np.tanh(r / radius) / np.maximum(r, 1e-12))
    return curves


def hairball(triangles: int = 100_000, seed: int = 0) -> ProceduralScene:
    """A ball of random curvy three-sided tubes above a ground plane: incoherent geometry."""
    triangles = check_triangles(triangles, "hairball")
    seed = check_seed(seed, "hairball")
    rng = np.random.default_rng(seed)
    ball_r, center = 5.0, np.array([0.0, 6.6, 0.0])
    sides = 3
    segs = max(8, int(0.95 * triangles) // (2 * sides))
    k = int(np.clip(round(2.5 * segs ** (1 / 3)), 8, 64))
    n = max(1, round(segs / k))
    paths = center + _strands(rng, n, k + 1, ball_r)
    thick = ball_r * 0.07 * (max(n, 20) / 20.0) ** -0.5
    radius = thick * rng.uniform(0.7, 1.3, n)
    h_verts, h_faces = tubes(paths, radius, sides)
    palette = np.array(
        [[0.55, 0.30, 0.10], [0.75, 0.55, 0.25], [0.30, 0.12, 0.05], [0.20, 0.35, 0.60], [0.65, 0.20, 0.15]]
    )
    strand_col = palette[rng.integers(0, len(palette), n)] * rng.uniform(0.7, 1.1, (n, 1))
    b = MeshBuilder()
    b.add(h_verts, h_faces, np.repeat(strand_col, len(h_faces) // n, axis=0))
    checker_ground(b, rng, (0.0, 0.0, 0.0), 18.0, triangles - b.triangle_count, cell=2.0)
    light = sun(58.0, 30.0)
    camera = orbit_camera((1.6, 4.2, 1.0), 24.0, 130.0, 24.0, fov_y=50.0)
    return ProceduralScene(
        b.build("hairball"), camera, light, "hairball", {"triangles": triangles, "seed": seed}
    )


def _tentacle_paths(rng: np.random.Generator, n: int, points: int, spread: float) -> np.ndarray:
    """``n`` arms (n, points, 3) rooted on a disc of radius ``spread``, rising and curling over
    at the tip: each bends at a rate that grows along it, so its end rolls up into a spiral."""
    # Golden-angle layout, jittered: roots spread evenly without a grid's regular rows.
    k = np.arange(n) + 0.5
    root_r = spread * np.sqrt(k / n) * rng.uniform(0.92, 1.0, n)
    root_a = k * np.pi * (3.0 - np.sqrt(5.0)) + rng.uniform(-0.3, 0.3, n)
    root = np.stack([root_r * np.cos(root_a), np.zeros(n), root_r * np.sin(root_a)], -1)
    length = rng.uniform(0.5, 0.95, n) * spread
    heading = rng.uniform(0.0, 2 * np.pi, n)
    curl = rng.uniform(2.6, 5.6, n)
    sway = rng.uniform(0.0, 2 * np.pi, (n, 1))
    t = np.linspace(0.0, 1.0, points)[None, :]
    bend = curl[:, None] * t**3.0  # angle from the vertical
    turn = heading[:, None] + 0.6 * np.sin(3.0 * t + sway)  # the plane it bends in drifts
    step = np.stack([np.sin(bend) * np.cos(turn), np.cos(bend), np.sin(bend) * np.sin(turn)], -1) * (
        length[:, None, None] / (points - 1)
    )
    paths: np.ndarray = root[:, None, :] + np.concatenate(
        [np.zeros((n, 1, 3)), np.cumsum(step[:, :-1], 1)], 1
    )
    paths[..., 1] = np.maximum(paths[..., 1], 0.0)  # a curl never dips under the ground
    return paths


def tentacles(triangles: int = 200_000, seed: int = 0) -> ProceduralScene:
    """A bed of smooth, tapering tubes that rise from the ground and curl over at their tips:
    long curved occluders that shadow each other and the ground, scalable to millions of
    triangles (the paper's tentacle-like scene)."""
    triangles = check_triangles(triangles, "tentacles")
    seed = check_seed(seed, "tentacles")
    rng = np.random.default_rng(seed)
    spread, sides = 7.0, 8
    segs = max(8, int(0.92 * triangles) // (2 * sides))
    k = int(np.clip(round(3.0 * segs ** (1 / 3)), 8, 256))
    n = max(1, round(segs / k))
    paths = _tentacle_paths(rng, n, k + 1, spread)
    # Spaced by the arms' density, and never so fat that a curled tip folds through itself.
    thick = np.minimum(0.35 * spread * np.sqrt(np.pi / n), 0.07 * spread) * rng.uniform(0.7, 1.2, n)
    taper = 1.0 - 0.9 * np.linspace(0.0, 1.0, k + 1) ** 0.8
    t_verts, t_faces = tubes(paths, thick[:, None] * taper[None, :], sides)
    # Per arm a hue between coral and violet, paler towards the tip.
    mix = rng.uniform(0.0, 1.0, (n, 1))
    arm = (1 - mix) * np.array([0.80, 0.30, 0.22]) + mix * np.array([0.45, 0.22, 0.55])
    along = np.repeat(np.linspace(0.0, 1.0, k), 2 * sides)
    cols = arm[:, None, :] * (0.75 + 0.25 * along[None, :, None]) + 0.25 * along[None, :, None] ** 2
    b = MeshBuilder()
    b.add(t_verts, t_faces, cols.reshape(-1, 3))
    checker_ground(
        b, rng, (0.0, 0.0, 0.0), 1.9 * spread, triangles - b.triangle_count, cell=2.0, base=(0.48, 0.44, 0.36)
    )
    light = sun(38.0, 215.0)
    camera = orbit_camera((0.0, 2.0, 0.0), 16.5, 120.0, 28.0, fov_y=50.0)
    return ProceduralScene(
        b.build("tentacles"), camera, light, "tentacles", {"triangles": triangles, "seed": seed}
    )
