"""hdes: real-time monocular human depth estimation and segmentation."""

__version__ = "0.1.0"
