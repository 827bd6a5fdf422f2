"""izbshadow: exact, alias-free hard shadows with irregular z-buffers (Wyman et al. 2015)."""

from .camera import Camera
from .errors import (
    IzbContextError,
    IzbError,
    IzbLimitError,
    IzbOverflowError,
    IzbValueError,
    RendererReleasedError,
    ShaderCompileError,
)
from .lights import DirectionalLight, PointLight, SpotLight
from .renderer import ShadowRenderer
from .result import RenderResult
from .scene import Scene
from .settings import Settings

__version__ = "0.1.0"

__all__ = [
    "Camera",
    "DirectionalLight",
    "IzbContextError",
    "IzbError",
    "IzbLimitError",
    "IzbOverflowError",
    "IzbValueError",
    "PointLight",
    "RenderResult",
    "RendererReleasedError",
    "Scene",
    "Settings",
    "ShaderCompileError",
    "ShadowRenderer",
    "SpotLight",
    "__version__",
]
