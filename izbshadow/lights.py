"""Light sources: directional, spot and point.

A light's *direction* is the way its light travels (from the light towards the scene).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from izbshadow.camera import _vec3
from izbshadow.errors import IzbValueError


def _unit(value: object, name: str) -> np.ndarray:
    vec = _vec3(value, name)
    norm = np.linalg.norm(vec)
    if norm == 0.0:
        raise IzbValueError(f"{name} has zero length; give the way the light travels, e.g. (0, -1, 0)")
    unit: np.ndarray = vec / norm
    unit.setflags(write=False)
    return unit


def _color(value: object) -> np.ndarray:
    col = _vec3(value, "color")
    if np.any(col < 0):
        raise IzbValueError(f"color must be non-negative linear RGB, got {col.tolist()}")
    col.setflags(write=False)
    return col


class Light:
    """Base class of the light types; ``color`` is linear RGB times intensity."""

    color: np.ndarray


@dataclass(frozen=True, init=False)
class DirectionalLight(Light):
    """Light from infinitely far away, travelling along ``direction``."""

    direction: np.ndarray
    color: np.ndarray

    def __init__(self, direction: object, color: object = (1.0, 1.0, 1.0)) -> None:
        object.__setattr__(self, "direction", _unit(direction, "direction"))
        object.__setattr__(self, "color", _color(color))


@dataclass(frozen=True, init=False)
class SpotLight(Light):
    """A point light limited to a cone; ``angle`` is the full cone angle in degrees."""

    position: np.ndarray
    direction: np.ndarray
    angle: float
    color: np.ndarray

    def __init__(
        self,
        position: object,
        direction: object,
        angle: float = 60.0,
        color: object = (1.0, 1.0, 1.0),
    ) -> None:
        angle = float(angle)
        if not (0.0 < angle < 180.0):
            raise IzbValueError(f"angle (the full cone angle) must be in (0, 180) degrees, got {angle}")
        pos = _vec3(position, "position")
        pos.setflags(write=False)
        object.__setattr__(self, "position", pos)
        object.__setattr__(self, "direction", _unit(direction, "direction"))
        object.__setattr__(self, "angle", angle)
        object.__setattr__(self, "color", _color(color))


@dataclass(frozen=True, init=False)
class PointLight(Light):
    """A point light shining in every direction.

    The IZB gives it six frusta (the faces of a cube), so it may sit anywhere, inside the
    scene too. The shadow-map baseline uses one frustum, which must hold the visible samples
    within about 170 degrees as seen from the light.
    """

    position: np.ndarray
    color: np.ndarray

    def __init__(self, position: object, color: object = (1.0, 1.0, 1.0)) -> None:
        pos = _vec3(position, "position")
        pos.setflags(write=False)
        object.__setattr__(self, "position", pos)
        object.__setattr__(self, "color", _color(color))


def is_positional(light: Light) -> bool:
    """True for lights with a position (spot, point), whose frustum is perspective."""
    return isinstance(light, (SpotLight, PointLight))
