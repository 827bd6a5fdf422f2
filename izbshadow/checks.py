"""Argument checks of the public types: single ``Settings`` field values (each returned in
its stored type: Python ints, floats, bools, tuples), image sizes, and the scene sizes
``render()`` accepts (its argument checks are ``izbshadow.renderer.check_render_arguments``);
each failure raises ``IzbValueError`` saying what to write."""

from __future__ import annotations

import contextlib
import math
import numbers
import operator
from collections.abc import Callable, Iterable, Sequence
from itertools import pairwise
from typing import Any, SupportsIndex, cast

import numpy as np

from izbshadow.errors import IzbValueError


def finite(value: float) -> bool:
    return math.isfinite(value)


def integer(name: str, value: object, hint: str = "an integer") -> int:
    """``value`` as an int: Python or NumPy integers; floats, bools and strings are refused."""
    if not isinstance(value, (bool, np.bool_)):
        try:
            return operator.index(cast(SupportsIndex, value))  # TypeError without __index__
        except TypeError:
            pass
    fix = f"; write {name}={int(value)}" if isinstance(value, float) and value.is_integer() else ""
    raise IzbValueError(f"{name} must be an integer ({hint}), got {value!r} ({type(value).__name__}){fix}")


def real(name: str, value: object) -> float:
    """``value`` as a float: Python or NumPy ints and floats; bools and strings are refused."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        fix = ""
        if isinstance(value, str):
            with contextlib.suppress(ValueError):
                fix = f"; write {name}={float(value)!r}, not a string"
        raise IzbValueError(f"{name} must be a number, got {value!r} ({type(value).__name__}){fix}")
    return float(value)


def boolean(name: str, value: object) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise IzbValueError(f"{name} must be True or False, got {value!r} ({type(value).__name__})")
    return bool(value)


def number_tuple(
    name: str,
    value: object,
    length: int,
    what: str,
    convert: Callable[[str, object], Any] = real,
) -> tuple[Any, ...]:
    """A fixed-length tuple field: any sequence (list, tuple, 1-d array) of ``length`` numbers."""
    if isinstance(value, np.ndarray):
        items = list(value) if value.ndim == 1 else None
    elif isinstance(value, Sequence) and not isinstance(value, (str, bytes)):
        items = list(value)
    else:
        items = None
    if items is None or len(items) != length:
        fix = ""
        if items is None and isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_)):
            fix = f"; write {name}=({', '.join([str(value)] * length)}) for the same value in each"
        raise IzbValueError(f"{name} must be {what}, got {value!r}{fix}")
    try:
        return tuple(convert(name, v) for v in items)
    except IzbValueError:
        raise IzbValueError(f"{name} must be {what}, got {value!r}") from None


def numeric_array(name: str, value: object) -> np.ndarray:
    """``value`` as a float64 array, refusing strings, bools and ragged nesting."""
    try:
        arr = np.asarray(value)
    except ValueError:
        arr = None
    if arr is None or arr.dtype.kind not in "iuf":
        raise IzbValueError(f"{name} must be a sequence of (x, y) number pairs, got {value!r}")
    return arr.astype(np.float64)


def split_fractions(value: object, cascades: int | None) -> tuple[float, ...]:
    """Cascade splits: ``cascades - 1`` increasing fractions in (0, 1); with ``cascades``
    None (chosen for the device), 1 to 3 of them, which then set the count."""
    try:
        # A value that is not iterable raises TypeError, refused below.
        fractions = tuple(real("cascade_splits", v) for v in cast(Iterable[object], value))
    except (TypeError, IzbValueError):
        fractions = ()
        valid = False
    else:
        valid = all(finite(v) for v in fractions)
    valid = (
        valid
        and (len(fractions) == cascades - 1 if cascades is not None else 1 <= len(fractions) <= 3)
        and all(0.0 < v < 1.0 for v in fractions)
        and all(a < b for a, b in pairwise(fractions))
    )
    if not valid:
        raise IzbValueError(
            f"cascade_splits must be {_split_count(cascades)} increasing fractions in (0, 1) "
            f"(log-scale positions between the nearest and furthest visible depth), got {value!r}"
        )
    return fractions


def _split_count(cascades: int | None) -> str:
    return "1 to 3 (cascades - 1)" if cascades is None else f"cascades - 1 = {cascades - 1}"


def choice(name: str, value: object, allowed: tuple[str, ...]) -> None:
    if not isinstance(value, str) or value not in allowed:
        raise IzbValueError(f"{name} must be one of {allowed}, got {value!r}")


def int_range(name: str, value: object, lo: int, hi: int) -> int:
    if isinstance(value, float) and value.is_integer() and not lo <= value <= hi:
        # Not "write name=8" for a value the range refuses anyway.
        raise IzbValueError(f"{name} must be an integer in [{lo}, {hi}], got {value!r}")
    as_int = integer(name, value, hint=f"in [{lo}, {hi}]")
    if not lo <= as_int <= hi:
        raise IzbValueError(f"{name} must be an integer in [{lo}, {hi}], got {value!r}")
    return as_int


def image_size(width: object, height: object) -> None:
    """Refuse an image size that is not two positive integers."""
    for name, value in (("width", width), ("height", height)):
        if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value <= 0:
            raise IzbValueError(f"{name} must be a positive integer, got {value!r}")


# Scene sizes (bounding-box diagonal, scene units) the float32 pipeline was checked for against
# Embree (docs/reliability.md); well outside it the IZB loses shadows.
SCENE_DIAGONAL_RANGE = (1e-7, 1e11)
