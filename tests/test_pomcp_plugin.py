"""The POMCP method plugin (examples/pomcp_peer): installed as a distribution, run through the
registry, deterministic for a seed.

The plugin and pomdp-py (at the constraints' version; its own dependencies are the project's)
are installed with pip into a temporary folder, never into the environment running the tests;
in-process tests import from that folder, the commands run in subprocesses whose PYTHONPATH
holds it, so importlib.metadata finds the plugin's entry point there.
"""

from __future__ import annotations

import importlib.util
import random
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
from objcomp_replay.planning.manipulation.config import PlannerConfig
from objcomp_replay.planning.manipulation.hypotheses import build_hypothesis_table
from objcomp_replay.planning.manipulation.pomdp_model import ManipulationPOMDP
from objcomp_replay.planning.manipulation.synthetic import BoxPatch, make_belief, make_percept
from objcomp_replay.types import Action

# every test needs the example plugin pip-installed into a folder first (the module fixture)
pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
PLUGIN = ROOT / "examples" / "pomcp_peer"
NAME = "pomcp"


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder holding the installed plugin (and pomdp-py when the environment lacks it)."""
    target = tmp_path_factory.mktemp("pomcp-site")
    wanted = [str(PLUGIN)]
    if importlib.util.find_spec("pomdp_py") is None:
        wanted.append("pomdp-py")
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
                    "-c", str(ROOT / "constraints.txt"), "--target", str(target), *wanted],
                   check=True, timeout=600)
    assert (target / "objcomp_pomcp").is_dir()
    assert list(target.glob("objcomp_pomcp-*.dist-info"))
    return target


@pytest.fixture(scope="module")
def plugin(site: Path):
    """The installed plugin's package, imported in this process."""
    sys.path.insert(0, str(site))
    try:
        import objcomp_pomcp
    finally:
        sys.path.remove(str(site))
    return objcomp_pomcp


def _scene(p_red: tuple[float, float]) -> tuple[ManipulationPOMDP, list[bytes], DecisionInputs]:
    """Two separate boxes, each surely one object, of the given P(red)."""
    boxes = [BoxPatch(-0.08, -0.02, -0.04, 0.02, 0.04, p_red=p_red[0]),
             BoxPatch(0.04, -0.02, 0.08, 0.02, 0.04, p_red=p_red[1])]
    pc = make_percept(boxes)
    belief = make_belief([[0, 1]])
    config = PlannerConfig()
    table = build_hypothesis_table(pc, belief, [], config)
    success = table.root_success()
    graspable = [k for k in range(table.n_hypotheses) if success[k].max() > 0]
    model = ManipulationPOMDP(table, "search", graspable, config)
    particles = model.initial_particles(config.n_particles, np.random.default_rng(0))
    inputs = DecisionInputs(belief=belief, percept=pc, history=[], task="search", config=config,
                            seed=3, solver_replay=None, table=table, success=success,
                            graspable=graspable)
    return model, particles, inputs


def test_pomcp_adapter_solves_tiger(plugin) -> None:
    """The adapter is generic: on Tiger, POMCP listens under a uniform belief and opens the
    other door when every particle has the tiger on the left."""
    from objcomp_pomcp.adapter import PomcpSettings, plan, uniform_rule

    from objcomp_replay.planning.problems.tiger import Tiger

    tiger = Tiger()
    settings = PomcpSettings(max_depth=3, discount=0.95, exploration_const=50.0, num_sims=3000)
    uniform = tiger.initial_particles(200, np.random.default_rng(0))
    assert plan(tiger, uniform, settings, uniform_rule, seed=1).action == "listen"
    left = [0] * 200
    sure = plan(tiger, left, settings, uniform_rule, seed=1)
    assert sure.action == "open-right" and sure.values["open-right"] > 5
    # pomdp-py's first simulation creates the root and rolls out from it; the others visit it
    assert sure.simulations == 3000 and sum(sure.visits.values()) == 2999


def test_pomcp_method_is_deterministic_and_leaves_random_alone(plugin) -> None:
    model, particles, _ = _scene((0.95, 0.05))
    method = plugin.METHOD
    assert isinstance(method, Method) and method.name == NAME and not method.hallucinates
    random.seed(12345)
    before = random.getstate()
    config = PlannerConfig()
    first = method.choose(model, particles, config, np.random.default_rng(0), 7)
    values = dict(method.last.values)
    assert random.getstate() == before  # pomdp-py's use of Python's random is scoped to the plan
    second = method.choose(model, particles, config, np.random.default_rng(0), 7)
    assert first == second and method.last.values == values
    assert method.last.simulations == plugin.NUM_SIMULATIONS


def test_pomcp_grasps_the_red_object_into_the_red_box_and_stops_on_nothing_to_gain(plugin) -> None:
    """Search rewards +1 for a fully red object in the red box, -1 for another there, 0 in the
    green box: a near-surely red box is worth grasping into the red box; when both boxes are
    near-surely not red, no move beats stopping."""
    method = plugin.METHOD
    model, particles, inputs = _scene((0.97, 0.03))
    action = method.choose(model, particles, PlannerConfig(), np.random.default_rng(0), 1)
    red = int(np.argmax(model.table.p_red))
    assert action == Action("grasp", red, "red_box"), action
    choice = method.decide(inputs)
    assert isinstance(choice, Choice)
    assert choice.candidates[choice.chosen] == Action("grasp", red, "red_box")
    assert inputs.info["iterations"] == plugin.NUM_SIMULATIONS  # recorded for a replay
    model, particles, inputs = _scene((0.03, 0.03))
    assert method.choose(model, particles, PlannerConfig(), np.random.default_rng(0), 1) == Action.stop()
    choice = method.decide(inputs)
    assert choice.candidates[choice.chosen] == Action.stop()


def test_pomcp_on_the_clock_records_its_simulations_and_replays_them(plugin) -> None:
    """With ``time_budget_s`` the plan runs on the clock like PPGI's; the simulations it completed
    are recorded as ``iterations``, and a replay given them re-runs the identical decision."""
    from objcomp_replay.methods import SolverReplay

    _, _, inputs = _scene((0.9, 0.2))
    inputs.config = PlannerConfig(time_budget_s=0.2)
    live = plugin.METHOD.decide(inputs)
    recorded = dict(inputs.info)
    assert recorded["iterations"] > 0 and plugin.METHOD.last.seconds < 0.2 + 0.1
    replay = SolverReplay.from_info(recorded)
    assert replay is not None and replay.iterations == recorded["iterations"]
    inputs.info, inputs.solver_replay = {}, replay
    again = plugin.METHOD.decide(inputs)
    assert again.chosen == live.chosen
    np.testing.assert_array_equal(again.values, live.values)


def test_tuning_accepts_training_suites_only(plugin) -> None:
    from objcomp_pomcp.tune import training_suite

    assert training_suite("search-v1") and training_suite("training-v1")
    assert not any(map(training_suite, ("search-v2", "clearing-v2", "search-v10", "search")))


@pytest.mark.slow
def test_pomcp_runs_in_simulate_verify_and_reproduce_search_model(site: Path, tmp_path: Path) -> None:
    env = _env(site)
    listed = _ok(subprocess.run([sys.executable, "-c",
                                 "from objcomp_replay.methods import names; print(names())"],
                                env=env, capture_output=True, text=True, timeout=300))
    assert NAME in listed.stdout

    sim = tmp_path / "sim"
    _ok(_cli(env, "simulate", "--task", "search", "--method", NAME, "--scenes", "1",
             "--max-steps", "1", "--out", sim, "--no-rrd", "--quiet"))
    table = pd.read_parquet(sim / "episodes.parquet")
    assert list(table["method"]) == [NAME]
    episode = sim / table["mcap"].iloc[0]
    _ok(_cli(env, "verify", episode))  # the decisions re-run bit for bit in another process
    # the tuning refuses the evaluation suite's scenes (simulate's default suite is search-v2)
    refused = subprocess.run([sys.executable, "-m", "objcomp_pomcp.tune", "--recordings", str(sim),
                              "--check-time"], env=env, capture_output=True, text=True, timeout=300)
    assert refused.returncode != 0 and "not a training suite" in refused.stderr

    rows = []
    for out in ("repro-a", "repro-b"):  # the same command twice: the same actions
        _ok(_cli(env, "reproduce", "--experiment", "search-model", "--scenes", "1",
                 "--recordings", episode, "--methods", f"pomdp,{NAME}", "--max-steps", "2",
                 "--out", tmp_path / out, "--quiet"))
        rows.append(pd.read_csv(tmp_path / out / "episodes.csv"))
    assert set(rows[0]["method"]) == {"pomdp", NAME}
    mine = [r[r["method"] == NAME].iloc[0] for r in rows]
    assert mine[0]["steps"] >= 1 and mine[0]["actions"] == mine[1]["actions"]
    assert mine[0]["reward"] == mine[1]["reward"]


def test_the_registered_comparison_recomputes_from_its_committed_folder(site: Path) -> None:
    """docs/pomcp-peer.md's marked numbers equal their recomputation from
    results/pomcp-peer/search-model-seed0 (the plugin installed: the analysis orders methods by
    the registry), and compare recomputes that folder's results.json exactly."""
    env = _env(site)
    folder = ROOT / "results" / "pomcp-peer" / "search-model-seed0"
    out = _ok(_cli(env, "compare", folder)).stdout
    assert "verdicts equal results.json" in out
    check = _ok(subprocess.run(
        [sys.executable, "-c",
         "import sys; from pathlib import Path; "
         "from objcomp_replay.reproduce.doc_numbers import check_document; "
         f"r = check_document(Path({str(ROOT / 'docs' / 'pomcp-peer.md')!r}), Path({str(ROOT)!r})); "
         "print(len(r.tables), r.checked); print(chr(10).join(r.problems)); "
         "sys.exit(1 if r.problems or not r.checked else 0)"],
        env=env, capture_output=True, text=True, timeout=600))
    tables, checked = map(int, check.stdout.split()[:2])
    assert tables == 2 and checked > 20
