"""A method plugin installed from its own folder runs everywhere a method name is accepted.

The plugin (examples/largest_hypothesis_first) is installed with pip into a temporary folder,
never into the environment running the tests; the commands then run in subprocesses whose
PYTHONPATH holds that folder, so importlib.metadata finds the plugin's entry point there.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from plugin_site import cli as _cli
from plugin_site import env_with as _env
from plugin_site import ok as _ok

from objcomp_replay.methods import Choice, DecisionInputs, Method

ROOT = Path(__file__).resolve().parents[1]
PLUGIN = ROOT / "examples" / "largest_hypothesis_first"
NAME = "largest-hypothesis-first"


@pytest.fixture(scope="module")
def plugin_env(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    target = tmp_path_factory.mktemp("plugin-site")
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
                    "--target", str(target), str(PLUGIN)], check=True, timeout=300)
    assert (target / "objcomp_largest_first").is_dir()
    return _env(target)


def test_plugin_object_is_a_method_and_chooses_the_largest_footprint() -> None:
    """The plugin's decide, in process (imported from its folder): the grasp it picks is the
    largest-footprint graspable hypothesis of the most likely composition."""
    sys.path.insert(0, str(PLUGIN))
    try:
        from objcomp_largest_first import METHOD, footprint
    finally:
        sys.path.remove(str(PLUGIN))
    from objcomp_replay.planning.manipulation.config import PlannerConfig
    from objcomp_replay.planning.manipulation.hypotheses import build_hypothesis_table
    from objcomp_replay.planning.manipulation.synthetic import BoxPatch, make_belief, make_percept

    assert isinstance(METHOD, Method) and METHOD.name == NAME
    # three separate boxes of growing size (the middle one the largest) in the likelier composition
    boxes = [BoxPatch(-0.10, -0.02, -0.07, 0.01, 0.04, p_red=0.9),
             BoxPatch(-0.03, -0.03, 0.02, 0.02, 0.04, p_red=0.1),
             BoxPatch(0.06, -0.02, 0.09, 0.02, 0.04, p_red=0.9)]
    pc = make_percept(boxes)
    belief = make_belief([[0, 1, 2], [0, 0, 2]], [0.7, 0.3])
    config = PlannerConfig()
    table = build_hypothesis_table(pc, belief, [], config)
    success = table.root_success()
    graspable = [k for k in range(table.n_hypotheses) if success[k].max() > 0]
    for task, dest in (("clearing", "off_table"), ("search", "green_box")):
        inputs = DecisionInputs(belief=belief, percept=pc, history=[], task=task, config=config,
                                seed=0, solver_replay=None, table=table, success=success,
                                graspable=graspable)
        choice = METHOD.decide(inputs)
        assert isinstance(choice, Choice)
        action = choice.candidates[choice.chosen]
        members = [int(h) for h in belief.composition_hypotheses[0] if int(h) in graspable]
        biggest = max(members, key=lambda k: (footprint(table, k), -k))
        assert action.kind == "grasp" and action.target == biggest, (task, action)
        assert belief.hypotheses[biggest] == (1,)  # the middle box
        assert action.destination == dest  # the middle box is not observed red


@pytest.mark.slow
def test_plugin_runs_in_simulate_verify_counterfactual_branch_reproduce_and_compare(
        plugin_env: dict[str, str], tmp_path: Path) -> None:
    listed = _ok(subprocess.run([sys.executable, "-c",
                                 "from objcomp_replay.methods import names; print(names())"],
                                env=plugin_env, capture_output=True, text=True, timeout=300))
    assert NAME in listed.stdout

    sim = tmp_path / "sim"
    _ok(_cli(plugin_env, "simulate", "--task", "search", "--method", NAME, "--scenes", "1",
             "--max-steps", "2", "--out", sim, "--no-rrd", "--quiet"))
    table = pd.read_parquet(sim / "episodes.parquet")
    assert list(table["method"]) == [NAME]
    episode = sim / table["mcap"].iloc[0]
    _ok(_cli(plugin_env, "verify", episode))  # the plugin's decisions re-run bit for bit

    cf_path = tmp_path / "cf.parquet"
    _ok(_cli(plugin_env, "counterfactual", episode, "--methods", f"{NAME},max-utility",
             "--out", cf_path))
    cf = pd.read_parquet(cf_path)
    assert set(cf["method"]) == {NAME, "max-utility"}
    own = cf[cf["method"] == NAME]
    assert len(own) == table["steps"].iloc[0] and own["agrees"].all()

    branches = tmp_path / "branches"
    _ok(_cli(plugin_env, "branch", episode, "--at", "0", "--method", NAME, "--out", branches))
    bt = pd.read_parquet(branches / "branches.parquet")
    assert list(bt["method"]) == [NAME]

    repro = tmp_path / "repro"
    _ok(_cli(plugin_env, "reproduce", "--experiment", "search-model", "--scenes", "1",
             "--recordings", episode, "--methods", f"{NAME},best-segmentation",
             "--max-steps", "2", "--out", repro, "--quiet"))
    rows = pd.read_csv(repro / "episodes.csv")
    assert set(rows["method"]) == {NAME, "best-segmentation"}
    mine = rows[rows["method"] == NAME].iloc[0]
    assert mine["steps"] >= 1 and str(mine["actions"]).split(" | ")[0].startswith("grasp")

    out = _ok(_cli(plugin_env, "compare", sim)).stdout
    assert NAME in out

    # without the plugin the same name is one clear line and exit 2, before any work
    bare = _cli(_env(), "simulate", "--task", "search", "--method", NAME, "--scenes", "1",
                "--out", tmp_path / "bare")
    assert bare.returncode == 2 and not (tmp_path / "bare" / "episodes.parquet").exists()
    assert bare.stderr.count("\n") == 1 and f"unknown method {NAME!r}" in bare.stderr


@pytest.mark.slow
def test_unknown_method_is_one_line_and_exit_2_everywhere(tmp_path: Path) -> None:
    env = _env()
    data = ROOT / "tests" / "data" / "schema_v1_search_episode.mcap"
    for args in (["simulate", "--task", "search", "--method", "nope", "--scenes", "1",
                  "--out", tmp_path / "s"],
                 ["counterfactual", data, "--methods", "pomdp,nope", "--out", tmp_path / "c.csv"],
                 ["branch", data, "--at", "0", "--method", "nope", "--out", tmp_path / "b"],
                 ["reproduce", "--experiment", "search-model", "--scenes", "1", "--methods",
                  "nope", "--out", tmp_path / "r"]):
        result = _cli(env, *args)
        assert result.returncode == 2, (args, result.stderr)
        assert result.stderr.count("\n") == 1 and "'nope'" in result.stderr, result.stderr
        assert "Traceback" not in result.stderr
    assert not np.any([p.exists() for p in (tmp_path / "c.csv", tmp_path / "b", tmp_path / "r")])
