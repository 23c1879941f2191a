"""Figures of a run: the learning curve in the paper's style (Fig 1)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np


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


def rolling_mean(values: np.ndarray, window: int = 100) -> np.ndarray:
    """Mean of the last ``window`` values at each index (fewer at the start)."""
    sums = np.cumsum(np.insert(values, 0, 0.0))
    idx = np.arange(1, len(values) + 1)
    lo = np.maximum(idx - window, 0)
    return (sums[idx] - sums[lo]) / (idx - lo)


def learning_curve(episodes_csv: Path, out: Path) -> None:
    """Per-episode training reward (grey) and its 100-episode mean (red), one line per agent."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = read_episodes(episodes_csv)
    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=100)
    for agent, cols in sorted(data.items()):
        ax.plot(cols["episode"], cols["reward"], color="0.7", linewidth=0.5, alpha=0.6,
                label="episode reward" if agent == min(data) else None)
        ax.plot(cols["episode"], rolling_mean(cols["reward"]), color="tab:red", linewidth=1.2,
                label="100-episode mean" if agent == min(data) else None)
    ax.axhline(200, color="tab:green", linestyle="--", linewidth=0.8, label="solved (200)")
    ax.set_xlabel("training episode")
    ax.set_ylabel("reward")
    ax.set_title(f"Training reward ({len(data)} agent{'s' if len(data) != 1 else ''})")
    ax.legend(loc="lower right")
    fig.tight_layout()
    tmp = out.with_name(f".{out.name}.tmp.png")
    fig.savefig(tmp)
    plt.close(fig)
    tmp.replace(out)
