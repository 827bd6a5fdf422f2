"""Scene: triangles, per-face base colours, validated once and kept immutable.

The GPU works in scene-relative coordinates: ``vertices_local = vertices - origin``
with ``origin`` the centre of the bounding box, so scenes far from the world origin
keep float32 precision.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from izbshadow.errors import EmptySceneWarning, IzbValueError, warn_caller

DEFAULT_COLOR = (0.7, 0.7, 0.7)


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    """sRGB-encoded values in [0, 1] to linear (IEC 61966-2-1)."""
    c = np.asarray(c, dtype=np.float64)
    linear: np.ndarray = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    return linear


@dataclass(frozen=True, init=False, repr=False)
class Scene:
    """Triangles to render.

    Parameters
    ----------
    vertices : (N, 3) array_like of float
        World-space vertex positions.
    faces : (M, 3) array_like of int
        Vertex indices of each triangle.
    colors : (3,), (M, 3) or (N, 3) array_like of float, optional
        Linear RGB base colour in [0, 1]: one for all, one per face, or one per vertex
        (averaged over each face). Default light grey (0.7 linear).

    Zero-area triangles are dropped and counted in ``dropped_degenerate``; NaN or
    infinite vertices and out-of-range faces raise ``ValueError``.
    """

    vertices: np.ndarray
    faces: np.ndarray
    face_colors: np.ndarray
    origin: np.ndarray
    vertices_local: np.ndarray
    bounds: np.ndarray
    dropped_degenerate: int
    name: str

    def __init__(self, vertices: Any, faces: Any, colors: Any = None, name: str = "scene") -> None:
        verts = np.asarray(vertices, dtype=np.float64)
        if verts.size == 0:
            verts = verts.reshape(0, 3)
        if verts.ndim != 2 or verts.shape[1] != 3:
            raise IzbValueError(f"vertices must have shape (N, 3), got {verts.shape}")
        bad = ~np.isfinite(verts).all(axis=1)
        if bad.any():
            raise IzbValueError(
                f"{int(bad.sum())} of {len(verts)} vertices are NaN or infinite "
                f"(first at index {int(np.argmax(bad))}); remove or fix them"
            )
        faces_arr = np.asarray(faces)
        if faces_arr.size == 0:
            faces_arr = faces_arr.reshape(0, 3).astype(np.int64)
        if faces_arr.ndim != 2 or faces_arr.shape[1] != 3:
            raise IzbValueError(f"faces must have shape (M, 3), got {faces_arr.shape}")
        if not np.issubdtype(faces_arr.dtype, np.integer) and not np.all(np.mod(faces_arr, 1) == 0):
            raise IzbValueError("faces must hold integer vertex indices")
        faces_arr = faces_arr.astype(np.int64)
        out_of_range = ((faces_arr < 0) | (faces_arr >= len(verts))).any(axis=1)
        if out_of_range.any():
            raise IzbValueError(
                f"{int(out_of_range.sum())} faces index vertices outside [0, {len(verts) - 1}] "
                f"(first: face {int(np.argmax(out_of_range))} = "
                f"{faces_arr[int(np.argmax(out_of_range))].tolist()})"
            )
        face_colors = _face_colors(colors, len(verts), faces_arr)

        tri = verts[faces_arr] if len(faces_arr) else np.zeros((0, 3, 3))
        area2 = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
        keep = area2 > 0.0
        if len(faces_arr):
            origin = 0.5 * (verts[faces_arr].reshape(-1, 3).min(0) + verts[faces_arr].reshape(-1, 3).max(0))
        else:
            origin = np.zeros(3)
        local32 = (verts - origin).astype(np.float32)
        # Also drop triangles that collapse once stored in float32 (what the GPU sees).
        tri32 = local32[faces_arr].astype(np.float64) if len(faces_arr) else np.zeros((0, 3, 3))
        area32 = np.linalg.norm(np.cross(tri32[:, 1] - tri32[:, 0], tri32[:, 2] - tri32[:, 0]), axis=1)
        keep &= area32 > 0.0
        dropped = int((~keep).sum())
        faces_kept = faces_arr[keep].astype(np.uint32)
        colors_kept = face_colors[keep].astype(np.float32)
        if len(faces_kept):
            used = verts[faces_kept.reshape(-1)]
            bounds = np.stack([used.min(0), used.max(0)])
        else:
            bounds = np.zeros((2, 3))
            warn_caller(
                f"scene {name!r} has no (non-degenerate) triangles; it renders fully lit", EmptySceneWarning
            )
        for arr in (verts, faces_kept, colors_kept, origin, local32, bounds):
            arr.setflags(write=False)
        object.__setattr__(self, "vertices", verts)
        object.__setattr__(self, "faces", faces_kept)
        object.__setattr__(self, "face_colors", colors_kept)
        object.__setattr__(self, "origin", origin)
        object.__setattr__(self, "vertices_local", local32)
        object.__setattr__(self, "bounds", bounds)
        object.__setattr__(self, "dropped_degenerate", dropped)
        object.__setattr__(self, "name", name)

    def __hash__(self) -> int:
        return id(self)

    def __eq__(self, other: object) -> bool:
        return self is other

    def __repr__(self) -> str:
        lo, hi = self.bounds
        return (
            f"Scene({self.name!r}, {self.triangle_count:,} triangles, {len(self.vertices):,} vertices, "
            f"bounds {np.round(lo, 3).tolist()} .. {np.round(hi, 3).tolist()})"
        )

    @property
    def triangle_count(self) -> int:
        return len(self.faces)

    @property
    def diagonal(self) -> float:
        """Length of the bounding box diagonal (world units)."""
        return float(np.linalg.norm(self.bounds[1] - self.bounds[0]))

    def triangles_local(self) -> np.ndarray:
        """(M, 3, 3) float32 triangle corners in scene-relative coordinates."""
        return self.vertices_local[self.faces.astype(np.int64)]

    @classmethod
    def merge(cls, *scenes: Scene, name: str = "merged") -> Scene:
        """One scene holding the triangles and colours of all the given scenes."""
        verts, faces, colors, offset = [], [], [], 0
        for s in scenes:
            verts.append(s.vertices)
            faces.append(s.faces.astype(np.int64) + offset)
            colors.append(s.face_colors)
            offset += len(s.vertices)
        return cls(
            np.concatenate(verts) if verts else np.zeros((0, 3)),
            np.concatenate(faces) if faces else np.zeros((0, 3), np.int64),
            np.concatenate(colors) if colors else None,
            name=name,
        )

    @classmethod
    def from_pyrender(cls, scene: Any, name: str = "pyrender") -> Scene:
        """Scene from a ``pyrender.Scene``: every mesh primitive with its node pose and base
        colour (duck-typed: pyrender itself is not imported).
        :func:`izbshadow.interop.pyrender.view_from_pyrender` reads its camera and light."""
        verts, faces, colors, offset = [], [], [], 0
        for node in scene.mesh_nodes:
            pose = scene.get_pose(node)
            for prim in node.mesh.primitives:
                p = np.asarray(prim.positions, np.float64)
                idx = (
                    np.asarray(prim.indices).reshape(-1, 3)
                    if prim.indices is not None
                    else (np.arange(len(p)).reshape(-1, 3))
                )
                world = p @ pose[:3, :3].T + pose[:3, 3]
                factor = getattr(prim.material, "baseColorFactor", None)
                color = np.asarray(factor if factor is not None else (0.7, 0.7, 0.7, 1.0), np.float64)[:3]
                verts.append(world)
                faces.append(idx + offset)
                colors.append(np.tile(color, (len(idx), 1)))
                offset += len(p)
        if not verts:
            return cls(np.zeros((0, 3)), np.zeros((0, 3), int), name=name)
        return cls(np.concatenate(verts), np.concatenate(faces), np.concatenate(colors), name=name)

    @classmethod
    def from_trimesh(cls, mesh: Any, name: str | None = None) -> Scene:
        """Scene from a ``trimesh.Trimesh`` or a ``trimesh.Scene`` (node transforms applied).

        Base colours come from the visuals where present: face or vertex colours
        (sRGB, linearised), else a PBR material's base colour factor.
        """
        import trimesh

        if isinstance(mesh, trimesh.Scene):
            parts = []
            for node in mesh.graph.nodes_geometry:
                transform, geom_name = mesh.graph[node]
                geom = mesh.geometry[geom_name]
                if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
                    continue
                world = trimesh.transform_points(np.asarray(geom.vertices, np.float64), transform)
                parts.append((world, np.asarray(geom.faces), _trimesh_face_colors(geom)))
            label = name or "trimesh-scene"
        elif isinstance(mesh, trimesh.Trimesh):
            parts = [
                (np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces), _trimesh_face_colors(mesh))
            ]
            label = name or "trimesh"
        else:
            raise IzbValueError(
                f"from_trimesh takes a trimesh.Trimesh or trimesh.Scene, got {type(mesh).__name__}"
            )
        verts, faces, colors, offset = [], [], [], 0
        for v, f, c in parts:
            verts.append(v)
            faces.append(f.astype(np.int64) + offset)
            colors.append(c)
            offset += len(v)
        if not parts:
            return cls(np.zeros((0, 3)), np.zeros((0, 3), np.int64), name=label)
        return cls(np.concatenate(verts), np.concatenate(faces), np.concatenate(colors), name=label)


def _face_colors(colors: Any, n_vertices: int, faces: np.ndarray) -> np.ndarray:
    n_faces = len(faces)
    if colors is None:
        return np.tile(np.asarray(DEFAULT_COLOR, np.float64), (n_faces, 1))
    c = np.asarray(colors, dtype=np.float64)
    if c.shape == (3,):
        out = np.tile(c, (n_faces, 1))
    elif c.ndim == 2 and c.shape[1] in (3, 4) and c.shape[0] == n_faces:
        out = c[:, :3]
    elif c.ndim == 2 and c.shape[1] in (3, 4) and c.shape[0] == n_vertices:
        out = c[:, :3][faces].mean(axis=1) if n_faces else np.zeros((0, 3))
    else:
        raise IzbValueError(
            f"colors must have shape (3,), (M={n_faces}, 3) or (N={n_vertices}, 3), got {c.shape}"
        )
    if not np.all(np.isfinite(out)) or np.any(out < 0):
        raise IzbValueError("colors must be finite, non-negative linear RGB")
    return out


def _trimesh_face_colors(geom: Any) -> np.ndarray:
    """(M, 3) linear base colours of a trimesh geometry."""
    n = len(geom.faces)
    visual: Any = getattr(geom, "visual", None)  # a trimesh visual (untyped), or None
    kind = getattr(visual, "kind", None)
    try:
        if kind == "face":
            return srgb_to_linear(np.asarray(visual.face_colors)[:, :3] / 255.0)
        if kind == "vertex":
            vc = srgb_to_linear(np.asarray(visual.vertex_colors)[:, :3] / 255.0)
            per_face: np.ndarray = vc[np.asarray(geom.faces)].mean(axis=1)
            return per_face
        material = getattr(visual, "material", None)
        factor = getattr(material, "baseColorFactor", None)
        if factor is not None:
            f = np.asarray(factor, np.float64)[:3]
            if f.max() > 1.0:  # trimesh stores glTF factors as uint8 sRGB-like bytes
                f = srgb_to_linear(f / 255.0)
            return np.tile(f, (n, 1))
        main = getattr(material, "main_color", None)
        if main is not None:
            return np.tile(srgb_to_linear(np.asarray(main, np.float64)[:3] / 255.0), (n, 1))
    except (AttributeError, IndexError, ValueError):
        pass
    return np.tile(np.asarray(DEFAULT_COLOR, np.float64), (n, 1))
