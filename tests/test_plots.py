"""famula_lib.experiments.reading.plots and .world_figures: each figure has the panels, axes and labels that show the
result."""

import matplotlib

matplotlib.use("Agg")

import math

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.text import Text

from famula_lib.experiments.reading import plots, world_figures
from famula_lib.world.clock import ClockWorld


@pytest.fixture(autouse=True)
def close_figures():
    yield
    plt.close("all")


def texts(fig) -> list[str]:
    return [t.get_text() for ax in fig.axes for t in ax.texts] + [t.get_text() for t in fig.texts]


def legend_labels(ax) -> list[str]:
    legend = ax.get_legend()
    return [t.get_text() for t in legend.get_texts()] if legend else []


def low_curves(rng):
    return {"Goal derived reward": np.clip(rng.normal(1.0, 0.4, (5, 12)), 0, None),
            "Goal derived + tutoring + penalty": np.clip(rng.normal(2.0, 0.6, (5, 12)), 0, None)}


def test_learning_curves_at_a_low_score_are_readable_and_labelled(tmp_path, rng):
    random_scores = rng.normal(3.3, 1.3, 50)
    fig = plots.learning_curve_figure(low_curves(rng), "low scores",
                                      {"Goal derived reward": 38.0, "Goal derived + tutoring + penalty": 59.0},
                                      random_scores=random_scores)
    ax, full = fig.axes
    low, high = ax.get_ylim()
    assert low == 0 and 3.3 < high < 10  # fitted to the data and the random band, not 0-100
    assert full.get_ylim() == (0, 100) and "paper's scale" in full.get_title()
    labels = legend_labels(ax)
    assert "Goal derived reward (5 runs)" in labels
    assert any(label.startswith("random policy: 3.") and "(50 episodes)" in label for label in labels)
    assert "dashed: the paper's score_avg" in labels
    # the paper's values lie above the fitted range: named at the top edge, drawn and labelled on the 0-100 panel
    title = ax.get_legend().get_title().get_text().replace("\n", " ")
    assert "above this range" in title and "Goal derived reward 38" in title and "penalty 59" in title
    assert {"paper 38", "paper 59"} <= {t.get_text() for t in full.texts}
    assert ax.get_xlabel() == "training episode" and ax.get_ylabel().startswith("score")
    fig.savefig(tmp_path / "curves.png")
    assert (tmp_path / "curves.png").stat().st_size > 0


def test_learning_curves_near_the_paper_draw_its_labelled_lines_in_range(rng):
    fig = plots.learning_curve_figure({"training episodes": rng.normal(50, 4, (4, 10))}, "high",
                                      {"training episodes": 59.0}, paper_scale=False)
    (ax,) = fig.axes
    assert 59 < ax.get_ylim()[1] <= 100
    assert "paper: training episodes 59" in [t.get_text() for t in ax.texts]
    assert any(line.get_linestyle() == "--" and line.get_ydata()[0] == 59.0 for line in ax.lines)


def test_the_old_call_still_works():
    fig = plots.learning_curve_figure({"a": np.ones((2, 3))}, "t")
    assert len(fig.axes) == 2 and fig.axes[0].get_title() == "t"
    fig = plots.learning_curve_figure({"a": np.ones((2, 3))}, "t", ylim=(0, 100))
    assert fig.axes[0].get_ylim() == (0, 100)


def test_fitted_ylim():
    assert plots.fitted_ylim([2.0, 4.0]) == (0.0, pytest.approx(4.6))
    assert plots.fitted_ylim([95.0]) == (0.0, 100.0)
    assert plots.fitted_ylim([0.0]) == (0.0, 1.0)
    assert plots.fitted_ylim([float("nan")]) == (0.0, 1.0)


@pytest.fixture
def records(make_records):
    """Two learners and the random policy at low levels (1, 2 and 3 % of steps): 3 runs x 8 episodes each, greedy
    evaluations drawn at half the level, both clipped at 0."""
    return make_records({"goal": 1.0, "goal_tutoring_penalty": 2.0, "random": 3.0}, runs=3, episodes=8, clip=True,
                        greedy_level=lambda level: level / 2)


def test_section_curves_draw_the_random_setting_as_a_band(records):
    fig = plots.section_curves(records, "section")
    ax = fig.axes[0]
    labels = legend_labels(ax)
    assert [label for label in labels if "runs)" in label] == [
        "Goal derived reward (3 runs)", "Goal derived + tutoring + penalty (Boltzmann, L1) (3 runs)"]
    assert any(label.startswith("random policy:") and "(24 episodes)" in label for label in labels)
    assert ax.get_ylim()[1] < 20


def test_section_curves_take_given_random_scores(records):
    fig = plots.section_curves(records, "section", random_scores=np.full(7, 2.5))
    labels = legend_labels(fig.axes[0])
    assert "random policy: 2.5 ± 0.0 (7 episodes)" in labels
    assert "Random policy (no learning) (3 runs)" in labels  # given scores: the random record stays a curve


def test_figure_4_draws_the_best_setting_and_every_setting_of_a_world(records):
    figures = plots.figure_4(records, "goal_tutoring_penalty", "drive_50mN, full")
    assert sorted(figures) == ["all", "best"]
    best = legend_labels(figures["best"].axes[0])
    assert [label for label in best if "runs)" in label] == ["training episodes (3 runs)",
                                                             "greedy evaluation (3 runs)"]
    assert any(label.startswith("random policy:") for label in best)
    assert "drive_50mN, full" in figures["best"].axes[0].get_title()
    without_best = plots.figure_4({n: r for n, r in records.items() if n != "goal_tutoring_penalty"},
                                  "goal_tutoring_penalty", "w")
    assert sorted(without_best) == ["all"]  # a pending best setting: no panel, nothing drawn from elsewhere
    assert plots.figure_4({}, "goal_tutoring_penalty", "w") == {}
    assert plots.figure_4_names() == plots.figure_4_names("plausible") == {
        "best": "fig4_best_setting.png", "all": "fig4_all_settings.png"}
    assert plots.figure_4_names("drive_50mN")["best"] == "fig4_best_setting_drive_50mN.png"


def test_figure_4_of_every_setting_is_one_panel_per_setting_with_the_papers_level(records):
    fig = plots.figure_4(records, "goal_tutoring_penalty", "drive_50mN, full")["all"]
    shown = [ax for ax in fig.axes if ax.get_visible()]
    learners = [r for n, r in records.items() if n != "random"]
    assert [ax.get_title().rsplit("\n", 1)[0].replace("\n", " ") for ax in shown] == [r.setting.label
                                                                                   for r in learners]
    assert all(ax.get_title().rsplit("\n", 1)[1].startswith("ours ") for ax in shown)
    assert len({ax.get_ylim() for ax in shown}) == 1  # one shared scale
    for ax, rec in zip(shown, learners):  # each panel holds its own paper level, and only its own
        paper = [t.get_text() for t in ax.texts if t.get_text().startswith("paper ")]
        assert paper == ([f"paper {rec.setting.paper[1]:g}"] if rec.setting.paper else [])
        assert rec.setting.paper is None or ax.get_ylim()[1] >= rec.setting.paper[1]
        assert ax.patches or ax.collections  # the random band and the run spread
    assert "random policy" in fig._suptitle.get_text()


def test_heatmaps_share_one_scale_and_one_labelled_colour_bar(tmp_path, rng):
    long = "Goal derived + tutoring + penalty (Boltzmann exploration, L1 regularisation)"
    maps = {long: rng.random((8, 8)), "epsilon-greedy exploration": rng.random((8, 8)) ** 4 * 10}
    fig = plots.heatmap_figure(maps, "fingertip positions")
    panels = [ax for ax in fig.axes if ax.images]
    bars = [ax for ax in fig.axes if not ax.images]
    assert len(panels) == 2 and len(bars) == 1
    assert bars[0].get_ylabel() == "fraction of the steps in the cell"
    limits = {im.get_clim() for ax in panels for im in ax.images}
    assert len(limits) == 1
    vmax = max(float((m / m.sum()).max()) for m in maps.values())
    assert limits.pop() == pytest.approx((0.0, vmax))
    assert panels[0].get_title().replace("\n", " ") == long and "\n" in panels[0].get_title()
    fig.savefig(tmp_path / "heat.png")
    renderer = fig.canvas.get_renderer()
    width = fig.bbox.width
    for ax in panels:
        box = ax.title.get_window_extent(renderer)
        assert box.x0 >= 0 and box.x1 <= width  # not clipped


def test_representative_scene_is_open_and_its_labels_do_not_pile_up(tmp_path):
    world = world_figures.representative_world()
    p = world.params
    fx, fy = world.fingertip_position
    margin = 0.2 * p.area_width
    assert margin < fx < p.area_width - margin and margin < fy < p.area_height - margin  # not in a corner
    assert min(world.surface_distance_to_hand(h) for h in (0, 1)) > 0  # not touching
    scan = world.scan(10)
    assert scan.min() < 0.05 and scan.max() > 0.1  # a hand near, the boundary far
    fig = world_figures.scene_figure(world, n_rays=10)
    scene, bars, actions = fig.axes
    assert scene.get_xlabel() == "x (cm)" and scene.get_ylabel() == "y (cm)"
    assert "distance" in bars.get_xlabel() and len(bars.patches) == 10
    assert "actions" in actions.get_title()
    labels = [t for t in scene.texts if t.get_text().isdigit()]
    assert sorted(int(t.get_text()) for t in labels) == list(range(10))
    fig.savefig(tmp_path / "scene.png")
    renderer = fig.canvas.get_renderer()
    boxes = [Text.get_window_extent(t, renderer) for t in labels]  # the label, not its leader line
    assert not any(a.overlaps(b) for i, a in enumerate(boxes) for b in boxes[i + 1:])
    frame = scene.get_window_extent(renderer)
    assert all(frame.x0 <= b.x0 and b.x1 <= frame.x1 and frame.y0 <= b.y0 and b.y1 <= frame.y1 for b in boxes)


def test_scene_of_any_world_keeps_its_ray_labels_apart():
    world = ClockWorld()
    p = world.params
    world.reset((p.fingertip_radius + p.wall_radius + 0.001,) * 2, (math.radians(45), math.radians(200)))
    fig = world_figures.scene_figure(world, n_rays=10)  # the fingertip in a corner: still readable
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    boxes = [Text.get_window_extent(t, renderer) for t in fig.axes[0].texts]
    assert not any(a.overlaps(b) for i, a in enumerate(boxes) for b in boxes[i + 1:])


def test_edge_fraction_and_occupancy_panels(tmp_path):
    from famula_lib.experiments.reading.plots import edge_fraction, occupancy_figure, trace_histogram

    assert edge_fraction(np.ones((8, 8))) == pytest.approx(28 / 64)
    inner = np.zeros((8, 8))
    inner[3, 4] = 5
    assert edge_fraction(inner) == 0.0 and np.isnan(edge_fraction(np.zeros((8, 8))))
    with pytest.raises(ValueError, match="B >= 3"):
        edge_fraction(np.ones((2, 2)))
    fig = occupancy_figure({"a": np.ones((8, 8)), "b": inner}, "occupancy")
    images = [ax for ax in fig.axes if ax.images]
    assert len(images) == 2 and "44 % of steps at the edge" in images[0].get_title()
    assert "0 % of steps at the edge" in images[1].get_title()
    assert {im.images[0].get_clim() for im in images} == {(0.0, 1.0)}  # one shared scale: b's single cell is the max
    fig.savefig(tmp_path / "occ.png")
    h = trace_histogram(np.array([[0.0, 0.0], [0.99, 0.5], [1.0, 1.0]]), bins=4)
    assert h.sum() == 3 and h[0, 0] == 1 and h[3, 2] == 1 and h[3, 3] == 1


def test_play_positions_traces_a_policy_deterministically():
    from famula_lib.experiments.studies.trained_agent import play_positions
    from famula_lib.world.policies import RandomPolicy

    a, score = play_positions(RandomPolicy(3), "drive_50mN", "goal", steps=50, seed=2)
    b, again = play_positions(RandomPolicy(3), "drive_50mN", "goal", steps=50, seed=2)
    assert a.shape == (50, 2) and ((0 <= a) & (a <= 1)).all() and score == again
    np.testing.assert_array_equal(a, b)


def test_a_curve_leaves_the_random_band_where_its_mean_stays_above_it():
    from famula_lib.experiments.reading.plots import leaves_band

    random = np.array([[8.0, 12.0], [8.0, 12.0]])  # band 10 +- 2: its top is 12
    scores = np.array([[14.0, 10.0, 13.0, 20.0], [14.0, 10.0, 15.0, 22.0]])  # means 14, 10, 14, 21
    assert leaves_band(scores, random) == 3  # episode 1 above the top, then back: it leaves for good at 3
    assert leaves_band(scores[:, :3], random) == 3 and leaves_band(np.full((2, 4), 13.0), random) == 1
    assert leaves_band(np.full((2, 4), 12.0), random) is None  # at the top is not above it
    assert leaves_band(scores[:, :2], random) is None  # the last episode is back in the band
    with pytest.raises(ValueError, match="random policy's scores"):
        leaves_band(scores, None)
