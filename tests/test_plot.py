"""plan.png: draw_plan is a reusable base map; the figure carries legend, scale bar and title."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import pytest
from matplotlib.image import imread
from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar

from groundstation.plot import draw_plan, plan_figure, write_plan_png
from planner.pipeline import plan_scenario
from planner.scenario import Scenario


@pytest.fixture(scope="module")
def tiny_result(tiny_scenario: Scenario):
    return plan_scenario(tiny_scenario)


def test_draw_plan_draws_on_any_axes(tiny_scenario: Scenario, tiny_result) -> None:
    fig, ax = plt.subplots()
    try:
        colours = draw_plan(ax, tiny_scenario, tiny_result)
        assert set(colours) == {v.id for v in tiny_scenario.vehicles}
        assert len(set(colours.values())) == len(colours)
        assert len(ax.patches) == 2 * len(tiny_scenario.zones)  # zone + dashed margin
        labels = {t.get_text() for t in ax.texts}
        for plan in tiny_result.vehicles:
            for order, task_id in enumerate(plan.task_ids, start=1):
                assert f"{task_id}\nv{plan.vehicle.id}#{order}" in labels
        # The base map can be drawn without a plan (the demo draws flown tracks over it).
        fig2, ax2 = plt.subplots()
        draw_plan(ax2, tiny_scenario)
        assert {f"{t.id}\nunassigned" for t in tiny_scenario.tasks} <= {
            t.get_text() for t in ax2.texts
        }
        plt.close(fig2)
    finally:
        plt.close(fig)


def test_figure_has_title_legend_and_scale_bar(tiny_scenario: Scenario, tiny_result) -> None:
    fig = plan_figure(tiny_scenario, tiny_result)
    try:
        ax = fig.axes[0]
        assert tiny_scenario.name in ax.get_title()
        assert f"{tiny_result.predicted_objective:.2f}" in ax.get_title()
        legend = [t.get_text() for t in ax.get_legend().get_texts()]
        assert "smoothed track" in legend and "predicted route" in legend
        assert any(a for a in ax.artists if isinstance(a, AnchoredSizeBar))
        assert ax.get_aspect() == 1.0
    finally:
        plt.close(fig)


def test_png_is_written(tmp_path, tiny_scenario: Scenario, tiny_result) -> None:
    path = write_plan_png(tmp_path / "plan.png", tiny_scenario, tiny_result)
    height, width, _ = imread(path).shape
    assert width >= 1000 and height >= 800
