"""Figures of a run: the learning curve in the paper's style (Fig 1), with what decided the test."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import numpy as np

from lunar_dqn.stats import SOLVED_AT as SOLVED  # the one threshold (LunarLander's)


def read_episodes(path: Path) -> dict[int, dict[str, np.ndarray]]:
    """episodes.csv as columns per agent: {agent: {column: array}}."""
    rows: dict[int, list[dict[str, str]]] = {}
    with path.open(newline="") as handle:
        for row in csv.DictReader(handle):
            rows.setdefault(int(row["agent"]), []).append(row)
    out = {}
    for agent, items in rows.items():
        out[agent] = {key: np.array([float(r[key]) if r[key] != "" else np.nan for r in items])
                      for key in ("episode", "env_steps", "reward", "length", "epsilon")}
    return out


def read_evaluations(path: Path) -> dict[int, dict[str, np.ndarray]]:
    """evaluations.csv as columns per agent: {agent: {env_steps, episodes, mean_reward, std_reward}};
    empty where the file is missing."""
    if not path.is_file():
        return {}
    rows: dict[int, list[dict[str, str]]] = {}
    with path.open(newline="") as handle:
        for row in csv.DictReader(handle):
            rows.setdefault(int(row["agent"]), []).append(row)
    return {agent: {key: np.array([float(r[key]) for r in items])
                    for key in ("env_steps", "episodes", "mean_reward", "std_reward")}
            for agent, items in rows.items()}


def rolling_mean(values: np.ndarray, window: int = 100) -> np.ndarray:
    """Mean of the last ``window`` values at each index (fewer at the start)."""
    sums = np.cumsum(np.insert(values, 0, 0.0))
    idx = np.arange(1, len(values) + 1)
    lo = np.maximum(idx - window, 0)
    return (sums[idx] - sums[lo]) / (idx - lo)


def tested_points(episodes: dict[int, dict[str, np.ndarray]], evaluations: dict[int, dict[str, np.ndarray]],
                  test: dict[str, Any] | None) -> dict[int, tuple[float, float | None]]:
    """Where each agent's tested weights come from: {agent: (training episode, evaluation mean or
    None)}, from test.json's ``tested_env_step`` (the best evaluation's, or the last step)."""
    out: dict[int, tuple[float, float | None]] = {}
    for entry in (test or {}).get("agents", []):
        k, step = entry.get("agent"), entry.get("tested_env_step")
        if k not in episodes or step is None:
            continue
        ev = evaluations.get(k)
        if ev is not None and len(ev["env_steps"]) and (ev["env_steps"] == step).any():
            i = int(np.nonzero(ev["env_steps"] == step)[0][0])
            out[k] = (float(ev["episodes"][i]) - 1, float(ev["mean_reward"][i]))
        else:   # the last weights: after the last episode
            out[k] = (float(episodes[k]["episode"][-1]), None)
    return out


def learning_curve(episodes_csv: Path, out: Path) -> None:
    """Write :func:`curve_figure` of the run whose episodes.csv is ``episodes_csv`` to ``out``
    (atomically)."""
    import matplotlib.pyplot as plt

    fig = curve_figure(episodes_csv)
    tmp = out.with_name(f".{out.name}.tmp.png")
    fig.savefig(tmp)
    plt.close(fig)
    tmp.replace(out)


def curve_figure(episodes_csv: Path) -> Any:
    """The run's learning curve (a matplotlib Figure): per-episode training reward (grey), its
    100-episode mean (red), the periodic greedy evaluations (blue, from evaluations.csv beside it)
    and where the tested weights were taken (purple: a star on the best evaluation, or a line at
    the last episode; from test.json beside it), one set of lines per agent; the legend sits below
    the axes, off the data."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    folder = episodes_csv.parent
    data = read_episodes(episodes_csv)
    evaluations = read_evaluations(folder / "evaluations.csv")
    test_path = folder / "test.json"
    test = json.loads(test_path.read_text()) if test_path.is_file() else None
    tested = tested_points(data, evaluations, test)
    fig, ax = plt.subplots(figsize=(8, 5), dpi=100, layout="constrained")
    first = min(data) if data else 0
    for agent, cols in sorted(data.items()):
        once = agent == first
        ax.plot(cols["episode"], cols["reward"], color="0.7", linewidth=0.5, alpha=0.6,
                label="training reward per episode" if once else None)
        ax.plot(cols["episode"], rolling_mean(cols["reward"]), color="tab:red", linewidth=1.2,
                label="100-episode mean" if once else None)
    for agent, ev in sorted(evaluations.items()):
        # an evaluation after n finished episodes sits at the last of them (episodes count from 0)
        ax.plot(ev["episodes"] - 1, ev["mean_reward"], color="tab:blue", linewidth=0.8, marker="o", markersize=3.5,
                label="greedy evaluation (mean)" if agent == min(evaluations) else None)
    labelled = set()
    for _, (x, y) in sorted(tested.items()):
        kind = "best evaluation" if y is not None else "last"
        ax.axvline(x, color="tab:purple", linestyle=":", linewidth=0.9,
                   label=f"tested weights ({kind})" if kind not in labelled else None)
        labelled.add(kind)
        if y is not None:
            ax.plot([x], [y], marker="*", markersize=13, color="tab:purple", markeredgecolor="black",
                    linestyle="none")
    ax.axhline(SOLVED, color="tab:green", linestyle="--", linewidth=0.8, label="solved (200)")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("training episode")
    ax.set_ylabel("reward per episode")
    ax.set_title(f"Learning curve, {len(data)} agent{'s' if len(data) != 1 else ''}", fontsize=10)
    fig.legend(loc="outside lower center", ncol=3, fontsize=8, frameon=False)
    return fig
