"""The pipeline's passes, one module each, named like their GLSL files (docs/pipeline.md)."""

from izbshadow.pipeline.passes.bounds import BoundsPass
from izbshadow.pipeline.passes.build_izb import BuildIzbPass
from izbshadow.pipeline.passes.gbuffer import GBufferPass
from izbshadow.pipeline.passes.light_raster import LightRasterPass
from izbshadow.pipeline.passes.light_walk import LightWalkPass
from izbshadow.pipeline.passes.shade import ShadePass
from izbshadow.pipeline.passes.shadow_map import ShadowMapPass
from izbshadow.pipeline.passes.zcull import ZCullPass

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
