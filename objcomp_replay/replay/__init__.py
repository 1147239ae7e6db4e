"""Replay stage: read recorded episodes back and re-enter the pipeline with recorded inputs."""

from objcomp_replay.replay.reader import ChannelInfo, EpisodeReader, StepSummary

__all__ = ["ChannelInfo", "EpisodeReader", "StepSummary"]
