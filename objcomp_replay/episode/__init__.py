"""The closed loop of one simulated episode and batches of them (the product's main job)."""

from objcomp_replay.episode.runner import EpisodeResult, run_episode, episode_name
from objcomp_replay.episode.batch import run_batch, summarise

__all__ = ["EpisodeResult", "run_episode", "episode_name", "run_batch", "summarise"]
