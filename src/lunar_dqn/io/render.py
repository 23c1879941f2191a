"""Watching the agent: GIF/MP4 of greedy episodes (headless) and a live window.

Frames come from Gymnasium's ``rgb_array`` rendering (400 × 600 × 3 for the lander), get an
overlay (episode, step, reward so far, action), and are written with imageio: GIF through
Pillow, MP4 through imageio-ffmpeg's bundled ffmpeg.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from lunar_dqn.core.envs import make_env
from lunar_dqn.core.evaluate import explore, test_seeds
from lunar_dqn.core.policy import Policy
from lunar_dqn.errors import LunarDQNError
from lunar_dqn.io.video_files import FORMATS, check_output, has_display, require_display  # noqa: F401 (the API)

ACTION_NAMES = {0: "noop", 1: "left engine", 2: "main engine", 3: "right engine"}


@dataclass
class Recording:
    """What :func:`record` wrote."""

    path: Path
    frames: int
    rewards: list[float]
    size: tuple[int, int]  # (height, width) of every frame


OVERLAY_FONT_PX = 16   # the overlay's text height on a 400 x 600 frame
TITLE_FONT_PX = 28
GIF_MAX_FPS = 50       # GIF delays are whole centiseconds, and browsers slow delays under 20 ms to 100 ms


@functools.cache
def font(size: int) -> ImageFont.ImageFont | ImageFont.FreeTypeFont:
    """Pillow's own font at ``size`` pixels (its small bitmap font where FreeType is missing)."""
    try:
        return ImageFont.load_default(size=size)
    except (TypeError, ImportError, OSError):
        return ImageFont.load_default()


def _overlay(frame: np.ndarray, lines: list[str]) -> np.ndarray:
    image = Image.fromarray(frame)
    draw = ImageDraw.Draw(image)
    face = font(OVERLAY_FONT_PX)
    step = OVERLAY_FONT_PX + 4
    width = max(draw.textlength(line, font=face) for line in lines)
    draw.rectangle((4, 4, 16 + width, 10 + step * len(lines)), fill=(0, 0, 0))
    for i, line in enumerate(lines):
        draw.text((10, 7 + step * i), line, fill=(255, 255, 255), font=face)
    return np.asarray(image)


def gif_durations(frames: int, fps: int) -> list[int]:
    """Per-frame GIF delays in ms, whole centiseconds (GIF's unit) whose running sum stays within
    5 ms of ``frames / fps`` seconds: at 30 fps 30, 40, 30, 30, 40, 30, ... (33.3 ms on average),
    where one delay for all would be 30 ms."""
    ends = [round(100 * (i + 1) / fps) * 10 for i in range(frames)]
    return [b - a for a, b in zip([0, *ends[:-1]], ends, strict=True)]


def _titles(shape: tuple[int, ...], text: str, count: int) -> list[np.ndarray]:
    """``count`` title frames: centred text over a bar that fills up (so no two frames are equal,
    and a GIF writer keeps every one)."""
    height, width = shape[0], shape[1]
    frames = []
    for i in range(count):
        image = Image.new("RGB", (width, height), (12, 12, 40))
        draw = ImageDraw.Draw(image)
        face = font(TITLE_FONT_PX)
        box = draw.textbbox((0, 0), text, font=face)
        draw.text(((width - box[2]) / 2, (height - box[3]) / 2), text, fill=(255, 255, 255), font=face)
        draw.rectangle((0, height - 6, int(width * (i + 1) / count), height), fill=(120, 120, 200))
        frames.append(np.asarray(image))
    return frames


# on_progress(episodes done, a fraction while rendering; note): a note before the video is written
RecordProgress = Callable[[float, str], None]


def episode_frames(policy: Policy, seed: int, epsilon: float, label: str,
                   on_step: Callable[[float], None] | None = None) -> tuple[list[np.ndarray], float]:
    """Render one episode of a one-agent ``policy`` reset with ``seed``; returns frames and return.
    ``on_step`` gets the share of the episode's step limit played so far, after each step."""
    env = make_env(policy.config.env_id, policy.config.env_kwargs, render_mode="rgb_array")
    limit = getattr(env.spec, "max_episode_steps", None) or 1000
    try:
        obs, _ = env.reset(seed=seed)
        n_actions = int(env.action_space.n)
        frames, total, step, done = [], 0.0, 0, False
        while not done:
            action = explore(policy(obs), seed, step, epsilon, n_actions)
            obs, reward, terminated, truncated, _ = env.step(action)
            total += float(reward)
            step += 1
            done = terminated or truncated
            frames.append(_overlay(env.render(), [label, f"step {step}", f"reward {total:8.1f}",
                                                  f"action {ACTION_NAMES.get(action, action)}"]))
            if on_step is not None:
                on_step(min(step / limit, 0.99))
        return frames, total
    finally:
        env.close()


def record(policy: Policy, out: str | Path, episodes: int = 1, seed: int = 0, epsilon: float = 0.0,
           fps: int = 30, overwrite: bool = False, on_progress: RecordProgress | None = None) -> Recording:
    """Write ``episodes`` greedy (ε = ``epsilon``) episodes of a one-agent policy to a GIF or MP4.

    Episodes use the test protocol's fixed seeds (``seed`` picks the set), unseen in training.
    Each episode is preceded by ``fps`` title frames (one second) naming its total reward. An
    existing ``out`` is refused unless ``overwrite``. ``on_progress(episodes, note)``: episodes
    rendered so far (fractional within one), and a note before the file is written (a GIF of
    thousands of frames takes a while).
    """
    path = check_output(out, overwrite)
    if episodes < 1 or fps < 1 or not 0 <= epsilon <= 1:
        raise LunarDQNError(f"episodes ({episodes}) and fps ({fps}) must be at least 1 and epsilon "
                            f"({epsilon}) in [0, 1]")
    if path.suffix.lower() == ".gif" and fps > GIF_MAX_FPS:
        raise LunarDQNError(f"--fps {fps} is too fast for a GIF (browsers show frames under 20 ms for 100 ms): "
                            f"use --fps {GIF_MAX_FPS} or less, or write an .mp4")
    seeds = test_seeds(1, episodes, seed)[0]
    frames: list[np.ndarray] = []
    rewards: list[float] = []
    for i, s in enumerate(seeds):
        on_step = None if on_progress is None else (lambda share, i=i: on_progress(i + share, ""))
        shown, total = episode_frames(policy, int(s), epsilon, f"episode {i + 1}/{episodes}", on_step)
        frames.extend(_titles(shown[0].shape, f"episode {i + 1}: reward {total:.1f}", fps))
        frames.extend(shown)
        rewards.append(total)
        if on_progress is not None:
            on_progress(i + 1, "")
    if on_progress is not None:
        on_progress(episodes, f"writing {path} ({len(frames):,} frames)")
    write_video(path, frames, fps)
    return Recording(path, len(frames), rewards, (frames[0].shape[0], frames[0].shape[1]))


def write_video(path: Path, frames: list[np.ndarray], fps: int) -> None:
    """Write frames ``(H, W, 3)`` uint8 beside ``path`` and rename into place."""
    import imageio.v2 as imageio

    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    try:
        if path.suffix.lower() == ".gif":
            imageio.mimsave(tmp, frames, format="GIF", duration=gif_durations(len(frames), fps), loop=0)
        else:
            with imageio.get_writer(tmp, format="FFMPEG", fps=fps, codec="libx264", quality=7,
                                    macro_block_size=8) as writer:
                for frame in frames:
                    writer.append_data(frame)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def watch(policy: Policy, episodes: int = 3, seed: int = 0) -> list[float]:
    """Play greedy episodes in a live window (``human`` render mode); returns their rewards."""
    require_display()
    env = make_env(policy.config.env_id, policy.config.env_kwargs, render_mode="human")
    rewards = []
    try:
        for s in test_seeds(1, episodes, seed)[0]:
            obs, _ = env.reset(seed=int(s))
            total, done = 0.0, False
            while not done:
                obs, reward, terminated, truncated, _ = env.step(policy(obs))
                total += float(reward)
                done = terminated or truncated
            rewards.append(total)
    finally:
        env.close()
    return rewards
