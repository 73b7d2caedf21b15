"""The paper's baselines, each extended to depth + segmentation the same way.

Each network keeps its published architecture; its final predictor emits `1 + num_classes`
channels instead of its original output (see `hdes.models.base.DepthSegNet`).
"""

from . import dfanet, espnet, fastdepth, lednet, liteseg  # noqa: F401  (registers the models)
