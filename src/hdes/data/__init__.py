"""Datasets in the hdes format: loading, transforms, synthetic generation, import, labelling."""

from .dataset import RGBDPersonDataset
from .format import DatasetError, FrameRecord, Intrinsics, PersonRecord
from .transforms import Transform, TransformConfig

__all__ = ["DatasetError", "FrameRecord", "Intrinsics", "PersonRecord", "RGBDPersonDataset", "Transform",
           "TransformConfig"]
