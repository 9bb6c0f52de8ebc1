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
        assert "smoothed track (arrows: direction of flight)" in legend
        assert "predicted route" in legend
        assert any(a for a in ax.artists if isinstance(a, AnchoredSizeBar))
        assert ax.get_aspect() == 1.0
    finally:
        plt.close(fig)


def test_png_is_written(tmp_path, tiny_scenario: Scenario, tiny_result) -> None:
    path = write_plan_png(tmp_path / "plan.png", tiny_scenario, tiny_result)
    height, width, _ = imread(path).shape
    assert width >= 1000 and height >= 800


# -- issue 13: arrows, the way home, the scale bar, unassigned reasons ---------------------

from dataclasses import replace  # noqa: E402

import numpy as np  # noqa: E402
import shapely  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.quiver import Quiver  # noqa: E402

from groundstation.plot import KM, arrow_points, split_track  # noqa: E402
from planner.scenario import Task  # noqa: E402


def _figure_texts(fig) -> list[str]:
    return [t.get_text() for t in fig.axes[0].texts]


def test_arrow_points_lie_on_the_line_and_point_forward() -> None:
    line = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]])  # east, then north
    pos, dirs = arrow_points(line, every=5.0)
    assert len(pos) == 4
    for (x, y), (dx, dy) in zip(pos, dirs, strict=True):
        if y == 0.0:  # on the first leg: heading east
            assert 0 < x < 10 and (dx, dy) == (1.0, 0.0)
        else:  # on the second leg: heading north
            assert x == 10.0 and 0 < y < 10 and (dx, dy) == (0.0, 1.0)


def test_tracks_carry_arrows_in_the_direction_of_flight(tiny_scenario, tiny_result) -> None:
    fig = plan_figure(tiny_scenario, tiny_result)
    ax = fig.axes[0]
    (quiver,) = [c for c in ax.collections if isinstance(c, Quiver)]
    tracks = [np.asarray(p.track.points) / KM for p in tiny_result.vehicles if p.has_tasks]
    assert 2 * len(tracks) <= quiver.N  # more than one arrow per track
    lines = [shapely.LineString(t) for t in tracks]
    for (x, y), u, v in zip(quiver.get_offsets(), quiver.U, quiver.V, strict=True):
        here = shapely.Point(x, y)
        line = min(lines, key=here.distance)
        assert line.distance(here) < 1e-6  # on a track
        # the track's own direction of travel there: a little further along minus here
        s0 = line.project(here)
        ahead = np.asarray(line.interpolate(s0 + 0.01).coords[0]) - (x, y)
        assert np.dot(ahead, (u, v)) > 0


def test_the_arrows_are_big_enough_to_see(tiny_scenario, tiny_result) -> None:
    fig = plan_figure(tiny_scenario, tiny_result)
    (quiver,) = [c for c in fig.axes[0].collections if isinstance(c, Quiver)]
    fig.canvas.draw()  # the arrows' shapes are made when drawn
    to_pixels = quiver.get_transform()
    for path in quiver.get_paths():
        width, height = np.ptp(to_pixels.transform(path.vertices), axis=0)
        assert max(width, height) >= 10  # pixels: an arrow head one can see


def test_the_way_home_is_drawn_apart_and_labelled(tiny_scenario, tiny_result) -> None:
    assert tiny_scenario.mission.end == "rtl"
    fig = plan_figure(tiny_scenario, tiny_result)
    ax = fig.axes[0]
    (home,) = [c for c in ax.collections if c.get_label() == "way home (RTL)"]
    plans = [p for p in tiny_result.vehicles if p.has_tasks]
    segments = home.get_segments()
    assert len(segments) == len(plans)
    for seg, plan in zip(segments, plans, strict=True):
        last_task = np.asarray(tiny_scenario.tasks[plan.task_indices[-1]].position) / KM
        assert np.allclose(seg[0], last_task, atol=1e-3)  # from the last task ...
        assert np.allclose(seg[-1], np.asarray(plan.vehicle.position) / KM)  # ... to the start
        out, back = split_track(tiny_scenario, plan)
        assert len(out) + len(back) == len(plan.track.points) + 1
    assert home.get_linestyle() != ax.collections[1].get_linestyle()  # not the outbound style
    assert _figure_texts(fig).count("way home (RTL)") == len(plans)
    assert "way home (RTL)" in [t.get_text() for t in ax.get_legend().get_texts()]


def test_no_way_home_when_the_mission_ends_away(tiny_scenario) -> None:
    mission = replace(tiny_scenario.mission, end="none", return_home=False)
    scenario = replace(tiny_scenario, mission=mission)
    result = plan_scenario(scenario)
    fig = plan_figure(scenario, result)
    ax = fig.axes[0]
    assert not [c for c in ax.collections if str(c.get_label()).startswith("way home")]
    assert not [t for t in _figure_texts(fig) if t.startswith("way home")]
    assert not [c for c in ax.get_legend().get_texts() if c.get_text().startswith("way home")]


def _corner_scenario(scenario: Scenario) -> Scenario:
    """tiny-2x4 with a task in each corner of the map and at the middle of each edge, so that
    every place a scale bar could go holds a label."""
    xs, ys = (-1500.0, 1500.0, 4500.0), (-2500.0, 1000.0, 5000.0)
    spots = [(x, y) for x in xs for y in ys if (x, y) != (1500.0, 1000.0)]  # not in the lake
    extra = tuple(
        Task(id=f"edge{k}", position=p, score=1.0, discount=0.001) for k, p in enumerate(spots)
    )
    return replace(scenario, tasks=scenario.tasks + extra)


@pytest.mark.parametrize("crowd", [False, True])
def test_the_scale_bar_covers_no_label(tiny_scenario, paper_scenario, crowd) -> None:
    scenario = _corner_scenario(tiny_scenario) if crowd else paper_scenario
    fig = plan_figure(scenario, plan_scenario(scenario))
    ax = fig.axes[0]
    renderer = fig.canvas.get_renderer()
    (bar,) = [a for a in ax.artists if isinstance(a, AnchoredSizeBar)]
    box = bar.get_window_extent(renderer)
    assert fig.bbox.contains(box.x0, box.y0) and fig.bbox.contains(box.x1, box.y1)
    assert bar.get_clip_on() is False or ax.bbox.contains(box.x0, box.y0)  # not clipped away
    for text in ax.texts:
        assert not box.overlaps(text.get_window_extent(renderer)), text.get_text()


def test_unassigned_tasks_say_why(tiny_scenario) -> None:
    vehicles = tuple(replace(v, range=9000.0) for v in tiny_scenario.vehicles)
    scenario = replace(tiny_scenario, vehicles=vehicles)
    result = plan_scenario(scenario)
    assert "b" in result.unassigned
    texts = _figure_texts(plan_figure(scenario, result))
    assert "b\nunassigned: out of range (v1 0.3 km short)" in texts
    legend = plan_figure(scenario, result).axes[0].get_legend().get_texts()
    assert "unassigned task (why)" in [t.get_text() for t in legend]


def test_one_collection_per_kind_of_line(paper_scenario) -> None:
    """The fleet's routes, tracks and waypoints are drawn as a few collections (vectorised),
    not one artist per vehicle."""
    result = plan_scenario(paper_scenario)
    ax = plan_figure(paper_scenario, result).axes[0]
    lines = [c for c in ax.collections if isinstance(c, LineCollection)]
    assert len(lines) <= 5
    assert len(ax.lines) == len(paper_scenario.vehicles)  # the starts only
