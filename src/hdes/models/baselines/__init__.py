"""The paper's baselines, each extended to depth + segmentation the same way.

Each network keeps its published architecture; its final predictor emits `1 + num_classes`
channels instead of its original output (see `hdes.models.base.DepthSegNet`).
Imported in the order of the paper's Table 6, which is the registry's listing order.
"""

from . import lednet, liteseg, espnet, fastdepth, dfanet  # noqa: F401,I001  (registers the models)
