"""Writers of episode recordings: the MCAP record of truth and the Rerun record for eyes."""

from recorders.episode_messages import depth_to_mm, mm_to_depth, quantize_depth
from recorders.mcap_recorder import McapEpisodeWriter
from recorders.msgs import SCHEMA_VERSION

__all__ = ["SCHEMA_VERSION", "McapEpisodeWriter", "depth_to_mm", "mm_to_depth", "quantize_depth"]
