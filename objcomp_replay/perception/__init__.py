"""Perception: RGB-D frame -> surface patches, candidate connections, P(same object) per pair.

``perceive`` is the stable entry point (docs/architecture.md); ``segment_frame`` is the same without
the pair model (training and evaluation use it).
"""

from objcomp_replay.perception.config import PerceptionConfig
from objcomp_replay.perception.pipeline import Segmentation, apply_pair_model, perceive, segment_frame

__all__ = ["PerceptionConfig", "Segmentation", "apply_pair_model", "perceive", "segment_frame"]
