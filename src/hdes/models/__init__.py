"""HDES-Net and the paper's baselines behind one registry.

    >>> from hdes import models
    >>> models.names()
    ['hdesnet', 'lednet', 'liteseg', 'espnet', 'fastdepth', 'dfanet']
    >>> model = models.build("hdesnet", aspp="original")
"""

from . import hdesnet  # noqa: F401,I001  (registers hdesnet first, then the baselines)
from . import baselines  # noqa: F401
from .aspp import ASPP_PRESETS, ASPPConfig
from .backbones import BACKBONES
from .base import DepthSegNet
from .hdesnet import VARIANTS
from .registry import build, names, options

__all__ = ["ASPP_PRESETS", "ASPPConfig", "BACKBONES", "DepthSegNet", "VARIANTS", "build", "names", "options"]
