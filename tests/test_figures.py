"""Every PNG figure the toolkit draws, rendered and looked at by the test: not blank, every text
inside the canvas (matplotlib's tight bounding boxes), legends off the data."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure
from matplotlib.image import imread
from matplotlib.legend import Legend
from matplotlib.text import Text

from analyzers.compare import build_report
from analyzers.plots import save_figure
from analyzers.step_figure import step_figure
from objcomp_replay.replay.reader import EpisodeReader
from objcomp_replay.sim.panel import panel_image
from tests.recording_fixtures import make_step
from tests.test_analyzers_stats import cf_table, episodes_table

SAMPLES = Path(__file__).resolve().parents[1] / "datasets" / "episodes"
METHODS = ("best-segmentation", "max-utility", "pomdp", "pomdp-hallucination")


def assert_not_blank(pixels: np.ndarray) -> None:
    flat = pixels.reshape(-1, pixels.shape[-1])
    assert pixels.std() > 0.05, "the image is (nearly) one colour"
    assert len(np.unique(flat, axis=0)) > 50, "the image has almost no content"


def assert_legible(fig: Figure, tmp_path: Path, name: str) -> None:
    """Texts within the canvas, legends not over any axes' data area, the PNG not blank."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    canvas = fig.bbox
    # tick labels are left to the tight bbox below: matplotlib keeps labels of ticks beyond the
    # view limits as invisible-in-practice artists that are never drawn
    ticks = {id(t) for ax in fig.get_axes()
             for t in (*ax.get_xticklabels(which="both"), *ax.get_yticklabels(which="both"))}
    texts = [t for t in fig.findobj(Text) if t.get_visible() and t.get_text().strip()
             and id(t) not in ticks]
    assert texts, "a figure without any text is not labelled"
    for t in texts:
        box = t.get_window_extent(renderer)
        assert box.x0 >= canvas.x0 - 1 and box.y0 >= canvas.y0 - 1 and \
            box.x1 <= canvas.x1 + 1 and box.y1 <= canvas.y1 + 1, \
            f"{name}: text {t.get_text()!r} at {box.bounds} is outside the canvas {canvas.bounds}"
    tight = fig.get_tightbbox(renderer)  # inches; everything drawn, tick labels included
    assert tight.x0 >= -0.01 and tight.y0 >= -0.01 and \
        tight.x1 * fig.dpi <= canvas.x1 + 1 and tight.y1 * fig.dpi <= canvas.y1 + 1, \
        f"{name}: drawn content {tight.bounds} (inches) exceeds the canvas"
    axes_boxes = [ax.get_window_extent(renderer) for ax in fig.get_axes()
                  if ax.get_label() != "<colorbar>"]
    for legend in fig.findobj(Legend):
        lb = legend.get_window_extent(renderer)
        for ab in axes_boxes:
            assert not lb.overlaps(ab), f"{name}: a legend covers an axes' data area"
    path = save_figure(fig, tmp_path / f"{name}.png")
    assert_not_blank(imread(path))


@pytest.fixture()
def timings() -> pd.DataFrame:
    return pd.DataFrame([{"episode": f"e{e}", "method": m, "step": s, "stage": st,
                          "seconds": 0.05 * (k + 1) * (s + 1) * (1 + j)}
                         for j, m in enumerate(METHODS) for e in range(2) for s in range(6)
                         for k, st in enumerate(("perceive", "belief", "decide"))])


@pytest.mark.slow
def test_compare_figure_with_all_panels_and_a_zero_reward(tmp_path, timings) -> None:
    episodes = episodes_table()
    episodes.loc[episodes.method == "best-segmentation", "reward"] = 0.0  # zero-height bars
    fig = build_report(episodes, cf_table(), timings).figure()
    assert_legible(fig, tmp_path, "compare")
    rewards = fig.get_axes()[0]
    labels = [t.get_text() for t in rewards.texts]
    assert "0.00\nn=12" in labels  # the zero bar says so instead of vanishing, with its n
    titles = {ax.get_title() for ax in fig.get_axes()}
    assert set(METHODS) <= titles  # one running-time panel per method, titled with it


@pytest.mark.slow
def test_compare_figure_rewards_only(tmp_path) -> None:
    fig = build_report(episodes_table(), pd.DataFrame()).figure()
    assert_legible(fig, tmp_path, "compare_rewards")


@pytest.mark.slow
def test_notebook_step_figure_one_action_per_position(tmp_path) -> None:
    episode = min(SAMPLES.glob("*.mcap"))
    table = pd.read_parquet(episode.with_suffix(".counterfactual.parquet"))
    rec = next(EpisodeReader(episode).steps())
    rows = table[table["step"] == rec.step]
    fig = step_figure(rec, rows, 3)
    assert_legible(fig, tmp_path, "step")
    values_ax = fig.get_axes()[-1]
    ticks = [t.get_text() for t in values_ax.get_xticklabels()]
    assert len(ticks) == len(set(ticks)) and rec.decision.action.label in ticks
    titles = [ax.get_title() for ax in fig.get_axes()]
    assert any(t.startswith("top 1: weight ") for t in titles)


def test_scene_panel_has_a_depth_scale() -> None:
    frame = make_step(0, height=240, width=320).frame
    img = panel_image(frame, "title")
    assert_not_blank(img.astype(np.float64) / 255.0)
    # the depth tile is wider than the others by the colour bar, which holds the turbo ramp
    assert img.shape[1] > 3 * 320
    strip = img[:, 2 * 320:img.shape[1] - 320]
    assert len(np.unique(strip.reshape(-1, 3), axis=0)) > 100


def test_perceive_png_has_a_legend_of_its_line_colours(tmp_path) -> None:
    import cv2

    from objcomp_replay.perception.overlay import LEGEND_HEIGHT, write_overlay

    step = make_step(0, height=240, width=320)
    path = write_overlay(tmp_path / "p.png", step.frame.rgb, step.percept, step.belief)
    img = cv2.cvtColor(cv2.imread(str(path)), cv2.COLOR_BGR2RGB)
    assert img.shape[0] == 240 + LEGEND_HEIGHT and img.shape[1] == 2 * 320
    legend = img[240:]
    assert_not_blank(legend.astype(np.float64) / 255.0)
    # the colour scale runs from the red of P = 0 to the green of P = 1, as the lines do
    ramp = legend[25, 8:88].astype(int)
    assert ramp[0, 0] > 200 and ramp[0, 1] < 60 and ramp[-1, 1] > ramp[0, 1] + 40


def _two_episode_table() -> pd.DataFrame:
    """n = 2 per method with a large spread: a t-interval reaching far below zero."""
    rows = []
    for method, rewards in {"best-segmentation": (0.0, 1.0), "max-utility": (0.0, 5.0),
                            "pomdp": (2.0, 2.0)}.items():
        for scene, r in enumerate(rewards):
            rows.append({"episode": f"clearing_{method}_{scene}", "task": "clearing",
                         "method": method, "scene": scene, "reward": r, "steps": 4})
    return pd.DataFrame(rows)


def test_rewards_axis_labels_title_and_n_for_a_non_negative_reward(tmp_path) -> None:
    from analyzers.plots import new_figure, plot_rewards, reward_floor
    from analyzers.rewards import reward_summary

    table = _two_episode_table()
    summary = reward_summary(table)
    assert (summary["reward_ci_low"] < -10).any()  # the case issue 26 saw: an axis to -15
    fig = new_figure(5.0, 3.8)
    ax = plot_rewards(summary, fig.add_subplot(1, 1, 1), floor=reward_floor(table),
                      title="clearing: mean reward, 2 scenes")
    assert_legible(fig, tmp_path, "rewards_n2")
    assert ax.get_ylim()[0] >= 0.0 and ax.get_title() == "clearing: mean reward, 2 scenes"
    assert "cut at 0" in ax.get_ylabel()
    labels = [t for t in ax.texts if t.get_gid() == "reward-label"]
    assert len(labels) == 3 and all(t.get_text().endswith("\nn=2") for t in labels)
    # each label sits at (or above) the top of its error bar, never inside the bar
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    tops = {round(float(r.reward_mean), 6): float(r.reward_ci_high) if np.isfinite(r.reward_ci_high)
            else float(r.reward_mean) for r in summary.itertuples()}
    for t in labels:
        mean = float(t.get_text().split("\n")[0])
        top = max(v for m, v in tops.items() if abs(m - mean) < 0.006)
        assert t.xy[1] >= top - 1e-9
        y_px = ax.transData.transform((0, top))[1]
        assert t.get_window_extent(renderer).y0 >= y_px  # the text box above the whisker
    # a table with a negative reward keeps the full interval and the axis below zero
    neg = table.assign(reward=table["reward"] - 3.0)
    assert reward_floor(neg) is None


def test_compare_figure_clips_a_non_negative_reward_at_zero() -> None:
    fig = build_report(_two_episode_table(), pd.DataFrame()).figure()
    rewards = fig.get_axes()[0]
    assert rewards.get_ylim()[0] >= 0.0 and rewards.get_title() == "reward"


def test_reproduce_figures_are_titled_with_what_they_count(tmp_path, monkeypatch) -> None:
    from objcomp_replay.reproduce import report

    saved: dict[str, Figure] = {}
    real_save = report.save_figure

    def keep(fig, path):  # the real writer, and the figure kept to look at
        saved[Path(path).name] = fig
        return real_save(fig, path)

    monkeypatch.setattr(report, "save_figure", keep)
    table = _two_episode_table().assign(run=0)
    table["actions"] = np.where(table["method"] == "pomdp", "grasp 1 | stop", "grasp 2 | stop")
    report.write_report(tmp_path, "search-model", table, pd.DataFrame())
    rewards = saved["rewards.png"].get_axes()[0]
    assert rewards.get_title() == "search-model: mean reward, 2 scenes"
    assert rewards.get_ylim()[0] >= 0.0
    agreement = saved["agreement.png"].get_axes()[0]
    assert agreement.get_title() == "same action as (share of first decisions)"
    assert (tmp_path / "rewards.png").stat().st_size > 0


def test_perceive_png_numbers_never_overlap_and_the_view_is_cropped(tmp_path) -> None:
    from objcomp_replay.perception.overlay import (focus_box, place_label, render_overlay,
                                                   render_panel)

    step = make_step(0, height=240, width=320, n_patches=12)
    placed: list = []
    render_overlay(step.frame.rgb, step.percept, placed=placed)
    assert len(placed) >= step.percept.n_patches
    boxes = [b for _, b in placed]
    for i, a in enumerate(boxes):
        for b in boxes[i + 1:]:
            assert not (a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]), (a, b)
    # a crowded spot: the second number goes elsewhere, and with no room left it is skipped
    taken: list = []
    first = place_label("0.50", (50, 50), (90, 50), taken, (320, 240))
    second = place_label("0.50", (50, 50), (90, 50), taken, (320, 240))
    assert first is not None and second is not None and second != first
    assert place_label("0.50", (2, 2), (3, 3), [(0, 0, 320, 240)], (320, 240)) is None
    # the frame is cropped to the patches: a small blob gets a box around it, the frame's aspect
    labels = np.full((480, 640), -1, np.int32)
    labels[200:240, 300:360] = 0
    u0, v0, u1, v1 = focus_box(labels)
    assert 0 <= u0 <= 300 and 360 <= u1 <= 640 and 0 <= v0 <= 200 and 240 <= v1 <= 480
    assert (u1 - u0) < 0.5 * 640 and abs((u1 - u0) / (v1 - v0) - 640 / 480) < 0.02
    panel = render_panel(step.frame.rgb, step.percept, step.belief)
    assert panel.shape[1] == 2 * 320
