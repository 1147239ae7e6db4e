"""Writers of episode recordings: the MCAP record of truth and the Rerun record for eyes."""

from recorders.mcap_recorder import McapEpisodeWriter
from recorders.msgs import SCHEMA_VERSION
from recorders.rerun_recorder import RerunEpisodeWriter

__all__ = ["SCHEMA_VERSION", "McapEpisodeWriter", "RerunEpisodeWriter"]
