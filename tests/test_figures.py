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


def test_compare_figure_with_all_panels_and_a_zero_reward(tmp_path, timings) -> None:
    episodes = episodes_table()
    episodes.loc[episodes.method == "best-segmentation", "reward"] = 0.0  # zero-height bars
    fig = build_report(episodes, cf_table(), timings).figure()
    assert_legible(fig, tmp_path, "compare")
    rewards = fig.get_axes()[0]
    labels = [t.get_text() for t in rewards.texts]
    assert "0.00" in labels  # the zero bar says so instead of vanishing
    titles = {ax.get_title() for ax in fig.get_axes()}
    assert set(METHODS) <= titles  # one running-time panel per method, titled with it


def test_compare_figure_rewards_only(tmp_path) -> None:
    fig = build_report(episodes_table(), pd.DataFrame()).figure()
    assert_legible(fig, tmp_path, "compare_rewards")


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
