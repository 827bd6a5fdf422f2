"""The pipeline's passes, one module each, named like their GLSL files (docs/pipeline.md)."""

from .bounds import BoundsPass
from .build_izb import BuildIzbPass
from .gbuffer import GBufferPass
from .light_raster import LightRasterPass
from .light_walk import LightWalkPass
from .shade import ShadePass
from .shadow_map import ShadowMapPass
from .zcull import ZCullPass

__all__ = [
    "BoundsPass",
    "BuildIzbPass",
    "GBufferPass",
    "LightRasterPass",
    "LightWalkPass",
    "ShadePass",
    "ShadowMapPass",
    "ZCullPass",
]
