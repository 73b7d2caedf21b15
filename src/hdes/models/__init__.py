"""HDES-Net and the paper's baselines behind one registry.

    >>> from hdes import models
    >>> model = models.build("hdesnet", aspp="original")
    >>> sorted(models.names())[:2]
    ['dfanet', 'espnet']
"""

from . import baselines, hdesnet  # noqa: F401  (registers the models)
from .aspp import ASPP_PRESETS, ASPPConfig
from .backbones import BACKBONES
from .base import DepthSegNet
from .hdesnet import VARIANTS
from .registry import build, names, options

__all__ = ["ASPP_PRESETS", "ASPPConfig", "BACKBONES", "DepthSegNet", "VARIANTS", "build", "names", "options"]
