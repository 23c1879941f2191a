"""Figures: the learning curve shows the evaluations and the tested weights; legends off the data,
whole episode ticks, titles that do not repeat the caption."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from lunar_dqn.io import rundir
from lunar_dqn.io.plots import curve_figure, learning_curve


def _run(folder: Path, episodes: int = 40, tested: str = "best") -> Path:
    """A fake run directory: episodes.csv, evaluations.csv (every 10 episodes) and test.json."""
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)
    lines = [",".join(rundir.EPISODE_COLUMNS)]
    for e in range(episodes):      # episodes count from 0, as train writes them
        lines.append(f"0,{e},{100 * (e + 1)},{-200 + 5 * e + rng.normal(0, 20):.2f},100,0.5,0.1,{e / 10}")
    (folder / rundir.EPISODES).write_text("\n".join(lines) + "\n")
    evals = [",".join(rundir.EVALUATION_COLUMNS)]
    for i, e in enumerate(range(10, episodes + 1, 10)):
        evals.append(f"0,{100 * e},{e},{[50.0, 230.0, 120.0, 90.0][i % 4]},10.0,0.0,{e / 10},0.1")
    (folder / rundir.EVALUATIONS).write_text("\n".join(evals) + "\n")
    step = 2000 if tested == "best" else 100 * episodes + 37   # not at an evaluation
    (folder / rundir.TEST).write_text(json.dumps({"agents": [{"agent": 0, "tested_env_step": step}]}))
    return folder / rundir.EPISODES


def _lines(fig, label: str):
    return [line for line in fig.axes[0].get_lines() if line.get_label() == label]


def test_the_curve_draws_the_evaluations_and_stars_the_tested_weights(tmp_path: Path):
    fig = curve_figure(_run(tmp_path / "run"))
    evals = _lines(fig, "greedy evaluation (mean)")
    assert len(evals) == 1 and list(evals[0].get_xdata()) == [9, 19, 29, 39]   # after episodes 10, 20, ...
    stars = [line for line in fig.axes[0].get_lines() if line.get_marker() == "*"]
    assert len(stars) == 1 and list(stars[0].get_xdata()) == [19] and list(stars[0].get_ydata()) == [230.0]
    assert _lines(fig, "tested weights (best evaluation)")


def test_the_solved_line_is_the_threshold_the_test_used(tmp_path: Path):
    episodes = _run(tmp_path / "run")
    assert list(_lines(curve_figure(episodes), "solved (200)")[0].get_ydata()) == [200, 200]  # no solved_at: 200
    (tmp_path / "run" / rundir.TEST).write_text(json.dumps(
        {"agents": [{"agent": 0, "tested_env_step": 2000, "solved_at": 475.0}]}))  # CartPole-v1's threshold
    fig = curve_figure(episodes)
    assert list(_lines(fig, "solved (475)")[0].get_ydata()) == [475, 475] and not _lines(fig, "solved (200)")


def test_the_last_weights_are_marked_at_the_last_episode(tmp_path: Path):
    fig = curve_figure(_run(tmp_path / "run", tested="last"))
    marks = _lines(fig, "tested weights (last)")
    assert len(marks) == 1 and list(marks[0].get_xdata()) == [39, 39]


@pytest.mark.parametrize("episodes", [3, 40])
def test_the_legend_is_off_the_data_and_episode_ticks_are_whole(tmp_path: Path, episodes: int):
    fig = curve_figure(_run(tmp_path / "run", episodes=episodes))
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    axes_box = fig.axes[0].get_window_extent(renderer)
    legends = fig.legends + [a.get_legend() for a in fig.axes if a.get_legend() is not None]
    assert legends and not any(axes_box.overlaps(legend.get_window_extent(renderer)) for legend in legends)
    ticks = fig.axes[0].get_xticks()
    assert all(float(t).is_integer() for t in ticks), ticks


def test_learning_curve_writes_a_png(tmp_path: Path):
    episodes = _run(tmp_path / "run")
    learning_curve(episodes, tmp_path / "run" / rundir.CURVE)
    assert (tmp_path / "run" / rundir.CURVE).read_bytes()[:4] == b"\x89PNG"


def _population(folder: Path, agents: int = 3, episodes: int = 40) -> Path:
    """A fake run of several agents, each evaluated every 10 episodes; agent k's tested weights
    are its evaluation after episode 20, except the last agent's, which are its last."""
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(1)
    lines, evals, entries = [",".join(rundir.EPISODE_COLUMNS)], [",".join(rundir.EVALUATION_COLUMNS)], []
    for e in range(episodes):
        for k in range(agents):
            lines.append(f"{k},{e},{100 * (e + 1)},{-200 + (5 + k) * e + rng.normal(0, 20):.2f},100,0.5,0.1,{e / 10}")
    for e in range(10, episodes + 1, 10):
        for k in range(agents):
            evals.append(f"{k},{100 * e},{e},{e * (3 + k)},10.0,0.0,{e / 10},0.1")
    for k in range(agents):
        step = 2000 if k < agents - 1 else 100 * episodes + 37   # not at an evaluation
        entries.append({"agent": k, "seed": 10 + k, "mean": 100.0 + k, "tested_env_step": step})
    (folder / rundir.EPISODES).write_text("\n".join(lines) + "\n")
    (folder / rundir.EVALUATIONS).write_text("\n".join(evals) + "\n")
    (folder / rundir.TEST).write_text(json.dumps({"agents": entries}))
    return folder / rundir.EPISODES


def test_several_agents_each_have_their_colour_legend_entry_and_tested_mark(tmp_path: Path):
    from matplotlib.colors import to_hex

    fig = curve_figure(_population(tmp_path / "run"))
    lines = fig.axes[0].get_lines()
    means = {line.get_label(): to_hex(line.get_color()) for line in lines if line.get_label().startswith("agent ")}
    assert list(means) == ["agent 0, seed 10, test 100.0", "agent 1, seed 11, test 101.0",
                           "agent 2, seed 12, test 102.0"]
    assert len(set(means.values())) == 3                        # one colour per agent
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert all(name in legend for name in means)                # a legend entry per agent
    assert {"tested weights (best evaluation)", "tested weights (last)"} <= set(legend)
    stars = [line for line in lines if line.get_marker() == "*"]
    assert sorted(to_hex(s.get_color()) for s in stars) == sorted(list(means.values())[:2])
    assert [list(s.get_xdata()) for s in stars] == [[19], [19]]
    last = [line for line in lines if line.get_linestyle() == ":" and list(line.get_xdata()) == [39, 39]]
    assert [to_hex(line.get_color()) for line in last] == [list(means.values())[2]]
    for line in lines:                                           # every agent's lines in that agent's colour
        if line.get_label().startswith("agent "):
            continue
        colour = to_hex(line.get_color())
        assert colour in means.values() or colour == to_hex("tab:green"), line.get_label()


def test_a_run_of_several_workers_marks_the_tested_weights(tmp_path: Path):
    """The merged run of --workers draws its curve before test.json is written: the marks come
    from the test it is given."""
    episodes = _population(tmp_path / "run")
    test = json.loads((tmp_path / "run" / rundir.TEST).read_text())
    (tmp_path / "run" / rundir.TEST).unlink()
    fig = curve_figure(episodes, test)
    assert len([line for line in fig.axes[0].get_lines() if line.get_marker() == "*"]) == 2


def test_many_agents_share_one_legend_entry(tmp_path: Path):
    fig = curve_figure(_population(tmp_path / "run", agents=14, episodes=12))
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "agents 0-13, one colour each" in legend and not any(t.startswith("agent 0,") for t in legend)
