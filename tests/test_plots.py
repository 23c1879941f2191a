"""Figures: the learning curve shows the evaluations and the tested weights; legends off the data,
whole episode ticks, titles that do not repeat the caption."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from lunar_dqn import rundir
from lunar_dqn.plots import curve_figure, learning_curve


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
