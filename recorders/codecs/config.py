"""Codec of the episode config and summary messages (``EpisodeConfig``, ``EpisodeSummary``)."""

from __future__ import annotations

from typing import Any

from objcomp_replay import types as T
from recorders import tagged_json
from recorders.msgs import SCHEMA_VERSION
from recorders.codecs.common import _check_int64, _extra_kwargs, _extras, _mapped, header


_CONFIG_FIELDS = _mapped(T.EpisodeConfig, "task", "method", "suite", "scene_index", "seed",
                         "max_steps", "width", "height", "camera_noise", "mcmc", "planner",
                         "software_version")


def config_msg(config: T.EpisodeConfig) -> dict[str, Any]:
    return {
        "schema_version": SCHEMA_VERSION, "software_version": str(config.software_version),
        "task": str(config.task), "method": str(config.method), "suite": str(config.suite),
        "scene_index": _check_int64("scene_index", config.scene_index),
        "seed": _check_int64("seed", config.seed), "max_steps": int(config.max_steps),
        "width": int(config.width), "height": int(config.height),
        "camera_noise": bool(config.camera_noise),
        "mcmc_json": tagged_json.dumps(config.mcmc, "config.mcmc"), "planner_json": tagged_json.dumps(config.planner, "config.planner"),
        "extra_json": _extras(config, _CONFIG_FIELDS),
    }


def config_from_msg(msg: Any) -> T.EpisodeConfig:
    return T.EpisodeConfig(
        task=msg.task, method=msg.method, suite=msg.suite, scene_index=int(msg.scene_index),
        seed=int(msg.seed), max_steps=int(msg.max_steps), width=int(msg.width),
        height=int(msg.height), camera_noise=bool(msg.camera_noise),
        mcmc=tagged_json.loads(msg.mcmc_json) or {}, planner=tagged_json.loads(msg.planner_json) or {},
        software_version=msg.software_version, **_extra_kwargs(T.EpisodeConfig, msg.extra_json))


def summary_msg(summary: dict[str, Any], n_steps: int, total_reward: float,
                stamp: float) -> dict[str, Any]:
    return {"header": header(stamp), "schema_version": SCHEMA_VERSION, "n_steps": int(n_steps),
            "total_reward": float(total_reward), "summary_json": tagged_json.dumps(dict(summary), "summary")}
