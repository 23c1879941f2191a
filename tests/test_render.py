"""Videos of the agent: frames counted, sized and not blank; errors for bad output or no display."""

from __future__ import annotations

import imageio.v2 as imageio
import numpy as np
import pytest
from conftest import run_cli

from lunar_dqn.config import Config
from lunar_dqn.core.networks import Layout
from lunar_dqn.core.policy import Policy
from lunar_dqn.errors import LunarDQNError
from lunar_dqn.io.render import record


@pytest.fixture(scope="module")
def policy() -> Policy:
    """An untrained lander policy (it crashes quickly, which keeps episodes short)."""
    sizes = (8, 16, 4)
    return Policy(Layout(sizes).init([0]), Layout(sizes), [Config(hidden_sizes=(16,), layer_norm=False, dueling=False)])


def _check_frames(frames: list[np.ndarray], expected: int) -> None:
    assert len(frames) == expected
    assert all(f.shape[:2] == (400, 600) for f in frames)
    stack = np.stack([f[..., :3] for f in frames]).astype(np.int16)
    assert np.abs(np.diff(stack, axis=0)).sum(axis=(1, 2, 3)).min() > 0  # every frame differs from the last
    episode = stack[-1]
    assert len(np.unique(episode.reshape(-1, 3), axis=0)) > 3  # terrain, sky, lander, flags: not one colour


def test_gif_has_title_and_episode_frames(policy, tmp_path):
    done = record(policy, tmp_path / "a.gif", episodes=2, fps=5)
    assert done.size == (400, 600) and len(done.rewards) == 2
    frames = imageio.mimread(tmp_path / "a.gif", memtest=False)
    _check_frames(frames, done.frames)
    assert done.frames > 2 * 5 + 2


def test_mp4_has_the_expected_frames(policy, tmp_path):
    done = record(policy, tmp_path / "a.mp4", episodes=1, fps=10)
    reader = imageio.get_reader(tmp_path / "a.mp4")
    frames = [frame for frame in reader]
    reader.close()
    _check_frames(frames, done.frames)


def test_same_seed_same_video_and_unknown_format(policy, tmp_path):
    a = record(policy, tmp_path / "a.gif", episodes=1, fps=2)
    b = record(policy, tmp_path / "b.gif", episodes=1, fps=2)
    assert a.rewards == b.rewards and (tmp_path / "a.gif").read_bytes() == (tmp_path / "b.gif").read_bytes()
    with pytest.raises(LunarDQNError, match=r"\.gif or \.mp4"):
        record(policy, tmp_path / "a.avi")
    with pytest.raises(LunarDQNError, match="does not exist"):
        record(policy, tmp_path / "nope" / "a.gif")


def test_watch_without_a_display_exits_2_with_one_line(tmp_path, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    import shutil

    from lunar_dqn.io.model_files import model_path

    model = tmp_path / "m.safetensors"
    shutil.copy(model_path("pretrained"), model)  # a model that loads: watch checks it before the display
    proc = run_cli("watch", model)
    assert proc.returncode == 2
    assert len(proc.stderr.splitlines()) == 1 and "no display" in proc.stderr and "record" in proc.stderr
    proc = run_cli("watch", tmp_path / "none.safetensors")  # no model there: said first, in one line
    assert proc.returncode == 2 and len(proc.stderr.splitlines()) == 1 and "does not exist" in proc.stderr
    proc = run_cli("record", tmp_path, "--out", tmp_path / "x.webm")
    assert proc.returncode == 2 and len(proc.stderr.splitlines()) == 1 and ".gif or .mp4" in proc.stderr


def test_capture_video_during_training(tiny, tmp_path):
    import lunar_dqn

    # no learning: the untrained lander crashes within ~100 steps, where a half-trained one may hover
    # its 1000 (the video is of the greedy policy of that moment, whatever it learnt): 21 s -> 4 s here
    quick = dict(env_steps=2000, eval_every=500, eval_episodes=1, learning_starts=10**6)
    lunar_dqn.train(tiny.replace(capture_video=True, video_every=2, **quick), tmp_path / "run")
    videos = sorted((tmp_path / "run" / "videos").iterdir())
    assert [p.name for p in videos] == ["agent0-step00001000.mp4", "agent0-step00002000.mp4"]
    for video in videos:  # a whole episode, not an empty file
        reader = imageio.get_reader(video)
        shapes = {frame.shape[:2] for frame in reader}
        reader.close()
        assert shapes == {(400, 600)} and reader.count_frames() > 10, video


def test_record_refuses_an_existing_file_unless_forced(policy, tmp_path):
    out = tmp_path / "a.gif"
    out.write_bytes(b"keep me")
    with pytest.raises(LunarDQNError, match="exists already.*--force"):
        record(policy, out, episodes=1, fps=2)
    assert out.read_bytes() == b"keep me"
    record(policy, out, episodes=1, fps=2, overwrite=True)
    assert out.read_bytes()[:3] == b"GIF"


def test_cli_record_refuses_an_existing_file_with_one_line(tmp_path):
    out = tmp_path / "landing.gif"
    out.write_bytes(b"keep me")
    proc = run_cli("record", "--pretrained", "--out", out)
    assert proc.returncode == 2 and len(proc.stderr.splitlines()) == 1 and "--force" in proc.stderr, proc.stderr
    assert out.read_bytes() == b"keep me"
    proc = run_cli("record", "--pretrained", "--out", out, "--fps", "2", "--force")
    assert proc.returncode == 0, proc.stderr
    assert out.read_bytes()[:3] == b"GIF"


@pytest.mark.parametrize("fps", [30, 25, 7])
def test_gif_frames_last_one_over_fps_on_average(policy, tmp_path, fps):
    """GIF delays are whole centiseconds: at 30 fps the frames alternate 30 and 40 ms so that 30
    of them last a second (one delay of 1000 / 30 ms was written as 30 ms: 10% fast)."""
    from PIL import Image

    done = record(policy, tmp_path / "a.gif", episodes=1, fps=fps)
    with Image.open(tmp_path / "a.gif") as gif:
        durations = []
        for i in range(gif.n_frames):
            gif.seek(i)
            durations.append(gif.info["duration"])
    assert len(durations) == done.frames
    elapsed = np.cumsum(durations)
    ideal = 1000 * np.arange(1, done.frames + 1) / fps
    assert np.abs(elapsed - ideal).max() <= 5.01, (durations[:6], fps)
    assert min(durations) >= 20


def test_gif_fps_too_fast_for_browsers_is_refused(policy, tmp_path):
    with pytest.raises(LunarDQNError, match="--fps 60 is too fast for a GIF"):
        record(policy, tmp_path / "a.gif", fps=60)
    assert not (tmp_path / "a.gif").exists()


def test_the_overlay_text_is_large_enough_to_read():
    from lunar_dqn.io.render import _overlay

    frame = np.full((400, 600, 3), 128, dtype=np.uint8)
    shown = _overlay(frame, ["episode 1/1", "step 12", "reward   -12.3", "action main engine"])
    box = np.all(shown == 0, axis=2)                       # the black panel behind the text
    rows, cols = np.nonzero(box)
    assert rows.max() - rows.min() >= 80 and cols.max() - cols.min() >= 150
    text = np.all(shown == 255, axis=2)
    first_line = np.nonzero(text[:30].any(axis=1))[0]      # the rows the first line's glyphs cover
    assert first_line.max() - first_line.min() >= 11       # Pillow's bitmap default was 8 px high
