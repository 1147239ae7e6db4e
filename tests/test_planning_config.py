"""Each planning default is declared once: PlannerConfig's flat fields take the parameter groups'
defaults, and the PPGI settings a config or a RockSample episode plans with carry every setting."""

from __future__ import annotations

import dataclasses

from objcomp_replay.planning.manipulation.attributes import AttributeParams
from objcomp_replay.planning.manipulation.config import PlannerConfig
from objcomp_replay.planning.manipulation.gripper import GripperSpec
from objcomp_replay.planning.manipulation.success import SuccessParams
from objcomp_replay.planning.ppgi import PPGI
from objcomp_replay.planning.ppgi.settings import PPGISettings
from objcomp_replay.planning.problems import Tiger
from objcomp_replay.planning.problems.rocksample_episode import RockSampleSettings


def test_default_config_builds_the_groups_at_their_own_defaults():
    cfg = PlannerConfig()
    assert cfg.gripper() == GripperSpec()
    assert cfg.success() == SuccessParams()
    assert cfg.attributes() == AttributeParams()


def test_solver_settings_carry_every_ppgi_setting_of_the_config():
    cfg = PlannerConfig(horizon=3, width=2, n_particles=40, iterations=5, discount=0.8, time_budget_s=0.5)
    s = cfg.solver()
    assert (s.horizon, s.width, s.n_particles, s.iterations, s.discount, s.time_budget_s) == (3, 2, 40, 5, 0.8, 0.5)
    assert s.rollout_depth == 0  # the manipulation POMDP's horizon covers the task
    planner = PPGI.from_settings(Tiger(), s, seed=4)
    assert planner.settings == s and planner.seed == 4


def test_rocksample_settings_hold_ppgi_settings_whole():
    names = {f.name for f in dataclasses.fields(RockSampleSettings)}
    assert names == {"ppgi", "warm_start", "leaf"}  # no PPGI field restated beside ``ppgi``
    ppgi = PPGISettings(horizon=6, iterations=3, discount=0.95, time_budget_s=0.2)
    assert RockSampleSettings(ppgi, leaf="mdp").solver() == ppgi
    assert RockSampleSettings(ppgi).solver() == dataclasses.replace(ppgi, rollout_depth=0)  # leaf "none"
    assert RockSampleSettings(ppgi).with_ppgi(time_budget_s=1.0).ppgi.time_budget_s == 1.0
