"""Pictures: one colour per model in every figure (experiments.palette), and figures built from
small synthetic inputs that read at a glance (experiments.plots.layout_problems: legends outside
the data, no overlapping text, labelled axes, colour bars on colourings)."""

import numpy as np
import pandas as pd
import pytest

from experiments import palette
from experiments.realism import FEATURES, SHARE
from tasnsc.predictors import registry

PLUGIN = "mypkg.models:Damped"


@pytest.fixture
def figures(monkeypatch):
    """The figures the plotting functions save, instead of writing them."""
    import experiments.figures
    import experiments.plots

    caught = []

    def keep(fig, out, dpi=110):
        caught.append(fig)
        return out

    monkeypatch.setattr(experiments.plots, "save_figure", keep)
    monkeypatch.setattr(experiments.figures, "save_figure", keep)
    return caught


def sweep_frame(models):
    rows = []
    for k, m in enumerate(models):
        for a in (45.0, 90.0, 135.0):
            acc, mhd = 70.0 + k + a / 45, 1.0 + 0.1 * k
            rows.append({"model": m, "test_angle": a, "accuracy": acc, "accuracy_ci_lo": acc - 4,
                         "accuracy_ci_hi": acc + 4, "mhd": mhd, "mhd_ci_lo": mhd - 0.2, "mhd_ci_hi": mhd + 0.2})
    return pd.DataFrame(rows)


def robustness_frame(models):
    rows = [{"model": m, "kind": kind, "error": e, "accuracy": 70.0 - k * e, "win_accuracy": 90.0 - e,
             "win_fde": 0.7 + 0.05 * k * e, "n_events": 30}
            for k, m in enumerate(models) for kind in ("angle", "shift") for e in (0.0, 1.0, 3.0)]
    rows += [{"model": m, "kind": "estimated", "error": 0.5, "accuracy": 68.0, "win_accuracy": 89.0, "win_fde": 0.75,
              "n_events": 30} for m in models]
    return pd.DataFrame(rows)


def realism_rep():
    rng = np.random.default_rng(0)
    sites = ("sim", "real:changchun", "real:chongqing")
    values = {s: {k: (rng.random(40) < 0.3).astype(float) if f[0] == SHARE else rng.uniform(*(f[3] or (0, 50)), 40)
                  for k, f in FEATURES.items()} for s in sites}
    return {"sim": "orthogonal", "real": ["changchun", "chongqing"], "n_pass": 3, "n_features": 9, "n_not_evaluated": 3,
            "features": {k: {"pass": [True, False, None][i % 3]} for i, k in enumerate(FEATURES)}, "_values": values}


def line_colours(fig):
    """label -> colour of every labelled line of ``fig`` (errorbars: their data line)."""
    from matplotlib.colors import to_hex

    out = {ln.get_label(): to_hex(ln.get_color()) for ax in fig.axes for ln in ax.get_lines()
           if not ln.get_label().startswith("_")}
    out.update({c.get_label(): to_hex(c.lines[0].get_color()) for ax in fig.axes for c in ax.containers
                if hasattr(c, "has_xerr")})
    return out


def test_registered_models_have_fixed_distinct_colours():
    colours = palette.registered_colours()
    assert list(colours) == list(registry.names())
    assert len(set(colours.values())) == len(colours)  # distinct
    assert {n: c for n, c in colours.items() if n in palette.FIXED} == {n: palette.FIXED[n] for n in colours}
    assert not set(colours.values()) & set(palette.PLUGIN_COLOURS)  # a plugin never takes a built-in's colour
    assert not set(colours.values()) & set(palette.SITE_COLOURS)


def test_names_map_to_their_model_colour():
    for name in registry.names():  # a model file's stem as `tasnsc robustness` names it
        assert palette.model_colour(f"{name}-A-s0") == palette.model_colour(name) == palette.registered_colours()[name]
    assert palette.model_key("tasnsc-signal-B-s3") == "tasnsc-signal"
    assert palette.model_key("knnx") == "knnx"  # a prefix alone is not the model
    c = palette.model_colour(PLUGIN)
    assert c in palette.PLUGIN_COLOURS and c == palette.model_colour(PLUGIN)
    assert len({palette.model_colour(f"pkg:Model{i}") for i in range(30)}) > 5  # the hash spreads names


def test_one_colour_per_model_across_figures(figures, tmp_path):
    from experiments.figures import sweep_plot
    from experiments.planners import _plot, planner_colour
    from experiments.robustness import plot_robustness

    models = [*registry.names(), PLUGIN]
    sweep_plot(sweep_frame(models), tmp_path / "s.png", 90.0)
    plot_robustness(robustness_frame(models), tmp_path / "r.png", kinds=["angle", "shift"], title="t",
                    corner_errors=pd.DataFrame({"angle_deg": [0.3], "point_m": [0.5]}))
    sweep, rob = (line_colours(f) for f in figures)
    one = sweep_frame(["cv"])
    sweep_plot(one[one.test_angle == 90.0], tmp_path / "one.png", 90.0)  # one test angle: nothing to dodge
    figures.pop()
    for m in models:
        assert sweep[palette.legend_label(m)] == rob[m] == palette.model_colour(m), m
    planners = ["ignore", "brake-cv", "brake-tasnsc", "creep-tasnsc", "brake-knn", f"brake-{PLUGIN}"]
    df = pd.DataFrame([{"planner": p, "seed": s, "collision": s == 0, "near_miss": s < 2, "min_distance_m": 2.0 + s,
                        "time_to_clear_s": 10.0 + s} for p in planners for s in range(3)])
    _plot(df, tmp_path / "p.png")
    assert planner_colour("brake-tasnsc") == planner_colour("creep-tasnsc") == palette.model_colour("tasnsc")
    assert planner_colour(f"brake-{PLUGIN}") == palette.model_colour(PLUGIN)
    assert planner_colour("ignore") == palette.NO_MODEL
    for fig in figures:
        assert fig.legends and all(ax.get_legend() is None for ax in fig.axes)  # one legend, beside the panels
        assert palette_layout(fig) == []


def palette_layout(fig):
    from experiments.plots import layout_problems

    return layout_problems(fig)


def test_realism_figure_reads(figures, tmp_path):
    from experiments.realism import realism_figure

    realism_figure(realism_rep(), tmp_path / "x.png")
    (fig,) = figures
    assert palette_layout(fig) == []
    hist = fig.axes[0]
    assert hist.get_ylabel().startswith("density")


def test_layout_check_finds_the_defects():
    from experiments.plots import _mpl, layout_problems

    plt = _mpl()
    fig, (a, b) = plt.subplots(1, 2, figsize=(4, 2))
    a.plot([0, 1], [0, 1], label="a line")
    a.legend(loc="upper left")
    a.set_title("a very long title that runs into the next panel's title")
    b.set_title("second")
    b.scatter([0, 1], [0, 1], c=[0, 1])
    found = " | ".join(layout_problems(fig))
    plt.close(fig)
    assert "legend lies over the data" in found and "overlaps" in found
    assert "has no label" in found and "no colour bar" in found


def test_scene_model_and_prediction_figures_read(figures, fitted_on_scene90, scene60, tmp_path):
    from experiments.figures import draw_prediction
    from experiments.model_plots import plot_frames, plot_patterns, plot_primitives
    from experiments.plots import figure, plot_scene
    from tasnsc import entry_events

    model = fitted_on_scene90("tasnsc")
    plot_primitives(model, tmp_path / "a.png", max_atoms=3)  # a few panels: the checks are per panel
    plot_patterns(model, tmp_path / "b.png", max_patterns=3)
    plot_frames(scene60, tmp_path / "c.png", max_tracks=30)
    plot_scene(scene60, tmp_path / "s.png")
    events, _ = entry_events(scene60)
    panels, axes = figure(1, 2, figsize=(7.4, 4.6))
    for ax, e in zip(axes, events[:2]):
        pred = model.predict(e.obs, scene60.corner(e.corner_id), e.signal)
        draw_prediction(ax, scene60, e, pred, f"track {e.track_id}")
    for fig in [*figures, panels]:
        assert palette_layout(fig) == [], fig.axes[0].get_title()
