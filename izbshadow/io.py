"""Deprecated alias of :mod:`izbshadow.image_io` (renamed so it shadows no standard-library
module); it goes in the next release."""

import warnings

from izbshadow.image_io import ATTRIBUTE_PREFIX, ImageIOError, linear_to_srgb8, read_exr, write_exr, write_png

warnings.warn(
    "izbshadow.io is now izbshadow.image_io; the old name goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

__all__ = ["ATTRIBUTE_PREFIX", "ImageIOError", "linear_to_srgb8", "read_exr", "write_exr", "write_png"]
