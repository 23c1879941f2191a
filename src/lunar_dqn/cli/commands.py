"""The ``lunar-dqn`` command: parses, calls the Python API, prints. No logic of its own."""

from __future__ import annotations

import argparse
import difflib
import json
import re
import sys
import time
from collections.abc import Sequence
from dataclasses import fields as dataclasses_fields
from pathlib import Path
from typing import Any, NoReturn

import yaml

from lunar_dqn import config as config_mod
from lunar_dqn.apps.terminal import TrainingProgress
from lunar_dqn.cli import options
from lunar_dqn.cli.experiment import COMMANDS as EXPERIMENT_COMMANDS  # experiment, reproduce
from lunar_dqn.cli.experiment import add_commands
from lunar_dqn.cli.options import EXIT_INTERRUPTED, all_cores_unless  # one --workers default
from lunar_dqn.cli.tune import COMMANDS as TUNE_COMMANDS  # tune
from lunar_dqn.cli.tune import add_command as add_tune_command
from lunar_dqn.cli.tune import upgrade_argv
from lunar_dqn.core import stopping
from lunar_dqn.errors import LunarDQNError
from lunar_dqn.io.model_files import check_model
from lunar_dqn.io.video_files import check_output, require_display

EXIT_BAD_INPUT = 2
QUICK_TEST_EPISODES = 20  # the quick try's --test-episodes: the README, docs/cli.md and train --help


_ARGV: list[str] = []  # the arguments being parsed, for messages that name the fix


class _Parser(argparse.ArgumentParser):
    """argparse that reports a bad argument on one line, with the fix where it knows it (exit 2)."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {explain_usage_error(message, _ARGV)} "
                                  f"(see {self.prog} --help)\n")


def explain_usage_error(message: str, argv: Sequence[str]) -> str:
    """argparse's ``message`` about ``argv``, rewritten to say the fix for the usual mistakes: a
    config key given as an option, ``--set key value``, an unquoted ``--set`` value that the shell
    split at a space, a misspelt command or choice."""
    choice = re.match(r"argument (\S+): invalid choice: '([^']*)' \(choose from (.*)\)$", message)
    if choice:
        name, given, options = choice[1], choice[2], re.findall(r"'([^']*)'", choice[3])
        close = difflib.get_close_matches(given, options, n=1)
        hint = f" (did you mean '{close[0]}'?)" if close else ""
        what = "command" if name in ("command", "config_command", "experiment_command", "tune_command") else name
        return f"unknown {what} '{given}'{hint}; choose from {', '.join(options)}"
    if not message.startswith("unrecognized arguments: "):
        return message
    argv = list(argv)
    keys = {f.name for f in dataclasses_fields(config_mod.Config)}
    takes_set = bool(argv) and argv[0] in ("train", "config", "experiment", "reproduce", "tune")  # commands with --set
    for i, token in enumerate(argv):
        prev = argv[i - 1] if i else ""
        before = argv[i - 2] if i > 1 else ""
        if takes_set and token.startswith("--") and token[2:].split("=")[0].replace("-", "_") in keys:
            key, _, value = token[2:].partition("=")
            value = value or (argv[i + 1] if i + 1 < len(argv) and not argv[i + 1].startswith("-") else "VALUE")
            return (f"{token.split('=')[0]} is not an option; {key.replace('-', '_')} is a config key: "
                    f"--set {key.replace('-', '_')}={value}")
        if before == "--set" and "=" not in prev and not token.startswith("-"):
            return f"--set takes key=value in one word: --set {prev}={token}"
        if before == "--set" and prev.count("{") + prev.count("[") > prev.count("}") + prev.count("]"):
            words, depth = [prev], prev.count("{") + prev.count("[") - prev.count("}") - prev.count("]")
            for word in argv[i:]:
                if depth <= 0:
                    break
                words.append(word)
                depth += word.count("{") + word.count("[") - word.count("}") - word.count("]")
            return f"the shell split the --set value at a space; quote it: --set '{' '.join(words)}'"
    return message


def _config_args(p: argparse.ArgumentParser) -> None:
    source = p.add_mutually_exclusive_group()
    source.add_argument("--preset", help="a shipped preset (lunar-dqn config presets); default: default")
    source.add_argument("--config", metavar="FILE.yaml",
                        help="a YAML file of key: value, or a run's config.yaml (all of its agents)")
    options.add_set(p, "override one config key (repeatable), e.g. --set gamma=0.99")


def _model_args(p: argparse.ArgumentParser, *, episodes: int, episodes_help: str, agent: int | None,
                agent_help: str, epsilon_help: str | None = None) -> None:
    """What evaluate, record and watch share: the model and the episodes to play with it (with
    ``epsilon_help``, also ``--epsilon`` and ``--no-progress``)."""
    p.add_argument("model", nargs="?", metavar="RUN_DIR|MODEL_FILE", help="a run directory or a model file")
    p.add_argument("--pretrained", action="store_true", help="the lander shipped with the package")
    p.add_argument("--episodes", type=int, default=episodes, help=f"{episodes_help} (default {episodes})")
    p.add_argument("--seed", type=int, default=0, help="which fixed set of unseen env seeds (default 0)")
    p.add_argument("--agent", type=int, default=agent, help=agent_help)
    if epsilon_help is not None:
        p.add_argument("--epsilon", type=float, default=0.0, help=f"{epsilon_help} (default 0)")
        options.add_no_progress(p)


def _model(args: argparse.Namespace) -> str:
    if args.pretrained == (args.model is not None):
        raise config_mod.ConfigError("give a RUN_DIR or MODEL_FILE, or --pretrained (one of them)")
    return "pretrained" if args.pretrained else args.model


def build_parser() -> argparse.ArgumentParser:
    from lunar_dqn.version import __version__

    parser = _Parser(prog="lunar-dqn", description="Deep Q-Learning on Gymnasium's Lunar Lander.")
    parser.add_argument("--version", action="version", version=f"lunar-dqn {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    _add_train(sub)
    _add_model_commands(sub)
    _add_resume_and_config(sub)
    add_commands(sub)
    add_tune_command(sub)
    _describe(sub)
    return parser


def _add_train(sub: argparse._SubParsersAction) -> None:
    t = sub.add_parser("train", help="train with a preset or config, then test the paper's way",
                       description="Train one agent, or --seeds N agents as one batched population, from a preset "
                                   "or a config file with --set overrides; then test each agent the paper's way "
                                   "(trials x greedy episodes on seeds training never used) and write the run "
                                   "directory (config.yaml, episodes.csv, evaluations.csv, test.json, "
                                   "model.safetensors, checkpoint/, learning_curve.png). Rerun a run with "
                                   "--config RUN_DIR/config.yaml; continue an interrupted one with resume.")
    _config_args(t)
    t.add_argument("--seeds", type=int, metavar="N",
                   help="train N agents (seeds S..S+N-1), batched, over --workers processes")
    options.add_workers(t, "processes to split the agents over (default: all cores, at most N; 1: one process)", "W")
    t.add_argument("--until-first-solved", action="store_true",
                   help="with --seeds N: end the run when its first agent is confirmed solved and ship that one "
                        "(config key ship_first_solved; one process)")
    t.add_argument("--seed", type=int, metavar="S", help="seed of the first agent (config key seed)")
    t.add_argument("--out", metavar="DIR", help="the run directory (default runs/<preset>-<date>-<time>)")
    options.add_device(t)
    t.add_argument("--capture-video", action="store_true", help="videos of greedy episodes in videos/")
    t.add_argument("--video-every", type=int, metavar="N", help="evaluations between videos (default 1)")
    t.add_argument("--test-trials", type=int, metavar="N",
                   help="trials of the final test (config key test_trials; default 10, the paper's)")
    t.add_argument("--test-episodes", type=int, metavar="N",
                   help="episodes per trial of the final test (config key test_episodes; default 100). For a "
                        f"quick try: --test-trials 1 --test-episodes {QUICK_TEST_EPISODES} (an untrained lander "
                        "hovers to the 1,000-step limit, so the paper's 1,000 test episodes take minutes)")
    options.add_no_progress(t)


def _add_model_commands(sub: argparse._SubParsersAction) -> None:
    """evaluate, record and watch: each takes a model (a run directory, a model file or --pretrained)."""
    one_agent = "which agent of a population (default 0)"
    e = sub.add_parser("evaluate", help="test a trained model: trials x greedy episodes on unseen seeds")
    _model_args(e, episodes=100, episodes_help="episodes per trial", agent=None,
                agent_help="evaluate only this agent of a population", epsilon_help="exploration during the test")
    e.add_argument("--trials", type=int, default=10, help="trials (default 10)")
    e.add_argument("--json", action="store_true", help="print the results as JSON")

    rec = sub.add_parser("record", help="write greedy episodes to a GIF or MP4 (headless)")
    _model_args(rec, episodes=1, episodes_help="episodes", agent=0, agent_help=one_agent, epsilon_help="exploration")
    rec.add_argument("--out", required=True, metavar="FILE.gif|FILE.mp4", help="the video to write")
    rec.add_argument("--fps", type=int, default=30, help="frames per second (default 30)")
    rec.add_argument("--force", action="store_true", help="overwrite the --out file if it exists")

    w = sub.add_parser("watch", help="play greedy episodes in a live window")
    _model_args(w, episodes=3, episodes_help="episodes", agent=0, agent_help=one_agent)


def _add_resume_and_config(sub: argparse._SubParsersAction) -> None:
    r = sub.add_parser("resume", help="continue an interrupted run from its last checkpoint",
                       description="Continue a run stopped by Ctrl-C, SIGTERM or a crash from its last checkpoint, "
                                   "exactly as if it had never stopped (the same episodes.csv, wall time aside), "
                                   "then test it. A finished run is refused.")
    r.add_argument("run_dir", metavar="RUN_DIR", help="the run directory given to train --out")
    options.add_no_progress(r)

    c = sub.add_parser("config", help="show the resolved config, or list the presets")
    csub = c.add_subparsers(dest="config_command", required=True, parser_class=_Parser)
    show = csub.add_parser("show", help="print the resolved config as YAML")
    _config_args(show)
    csub.add_parser("presets", help="list the shipped presets")
    explain = csub.add_parser("explain", help="each key's value, its one-line help, and whether the config uses it",
                              description="Print every config key (or KEY only) of the resolved config: its value, "
                                          "its one-line help, and, where the value does nothing under this config, "
                                          "why (e.g. epsilon_decay under the linear schedule).")
    explain.add_argument("key", nargs="?", metavar="KEY", help="one config key (default: all of them)")
    _config_args(explain)


def _describe(sub: Any) -> None:
    """Give every subcommand without a description its one-line help as one (``CMD --help``)."""
    for action in sub._choices_actions:
        parser = sub.choices[action.dest]
        if not parser.description:
            parser.description = action.help[:1].upper() + action.help[1:] + "."
        for nested in parser._actions:
            if isinstance(nested, argparse._SubParsersAction):
                _describe(nested)


def command() -> str:
    """How to run this command again, as printed in hints: ``lunar-dqn`` where this shell finds this
    very script on PATH (installed, or its venv activated: the user types the hint where the venv is
    active), else its path (``.venv/bin/lunar-dqn`` from ``make train``, the venv not active), or
    ``python -m lunar_dqn.cli`` when run that way."""
    import shutil
    from pathlib import Path

    def shown(path: Path) -> str:  # relative to here where it lies below, else absolute
        try:
            return str(path.absolute().relative_to(Path.cwd()))
        except ValueError:
            return str(path.absolute())

    script = Path(sys.argv[0]) if sys.argv and sys.argv[0] else None
    if script is not None and script.name == "__main__.py" and script.parent.name == "cli":
        return f"{shown(Path(sys.executable))} -m lunar_dqn.cli"
    if script is None or script.suffix == ".py" or not script.is_file():
        return "lunar-dqn"  # called from Python (tests, a notebook): the installed name
    found = shutil.which("lunar-dqn")
    if found is not None and Path(found).resolve() == script.resolve():  # on PATH: installed, or the venv active
        return "lunar-dqn"
    return shown(script)


def _hints(message: str) -> str:
    """A library message with its `lunar-dqn ...` hints in the form that runs (:func:`command`)."""
    return message.replace("`lunar-dqn ", f"`{command()} ")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``lunar-dqn`` console script; returns the exit code."""
    _ARGV[:] = upgrade_argv(sys.argv[1:] if argv is None else list(argv))
    args = build_parser().parse_args(_ARGV)
    try:
        return _COMMANDS[args.command](args)
    except LunarDQNError as exc:
        print(f"lunar-dqn {args.command}: error: {_hints(str(exc))}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:  # outside the training loop (which checkpoints and returns on Ctrl-C)
        print(f"lunar-dqn {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # e.g. `lunar-dqn evaluate ... --json | head`
        sys.stderr.close()
        return 0
    except OSError as exc:  # a full disk, a folder made read-only mid-run: checkpoints stay loadable
        where = f" ({exc.filename})" if exc.filename else ""
        print(f"lunar-dqn {args.command}: error: cannot write{where}: {exc.strerror or exc}; fix that, then "
              f"`{command()} resume RUN_DIR` continues from the last checkpoint", file=sys.stderr)
        return EXIT_BAD_INPUT


def _resolve(args: argparse.Namespace) -> list[config_mod.Config]:
    """One config per agent: several where ``--config`` is a population's config.yaml."""
    overrides = config_mod.parse_overrides(args.overrides)
    for key in ("seed", "device", "capture_video", "video_every", "test_trials", "test_episodes"):
        value = getattr(args, key, None)
        if value is not None and value is not False:  # not given (--capture-video: store_true)
            overrides[key] = value
    if getattr(args, "until_first_solved", False):
        overrides["ship_first_solved"] = True
    return config_mod.make_configs(args.preset, args.config, overrides)


def _cmd_train(args: argparse.Namespace) -> int:
    if args.seeds is not None and args.seeds < 1:
        raise config_mod.ConfigError(f"--seeds {args.seeds} is invalid: expected at least 1")
    configs = _resolve(args)
    if len(configs) > 1 and args.seeds is not None:
        seeds = ", ".join(str(c.seed) for c in configs)
        raise config_mod.ConfigError(f"--config {args.config} is a population of {len(configs)} agents (seeds "
                                     f"{seeds}) and reruns as it is: drop --seeds")
    from lunar_dqn.jobs import resolve_workers

    started = time.monotonic()
    agents = len(configs) if len(configs) > 1 else (args.seeds or 1)
    workers = resolve_workers(all_cores_unless(args.workers), agents)  # refuses a bad --workers now
    if configs[0].ship_first_solved:
        if args.workers not in (None, 1):
            raise config_mod.ConfigError(f"--until-first-solved trains the population in one process: drop "
                                         f"--workers {args.workers}")
        workers = 1
    from lunar_dqn.core.envs import probe_env  # gymnasium, not torch: a bad env or --out is one line, at once
    from lunar_dqn.io import rundir

    for env_id, env_kwargs in {(c.env_id, json.dumps(c.env_kwargs, sort_keys=True)) for c in configs}:
        probe_env(env_id, json.loads(env_kwargs))
    out = Path(args.out) if args.out else None
    if out is not None:
        rundir.check_new(out)
    with TrainingProgress(not args.no_progress) as show, stopping.acknowledge(not args.no_progress):
        show.say(_starting(agents, workers))  # before torch loads: the first seconds are not silent
        from lunar_dqn.apps.train import default_run_dir, train  # torch: only once the config is valid (seconds)

        out = out or default_run_dir(args.preset or ("custom" if args.config else "default"))
        result = train(configs if len(configs) > 1 else configs[0], out, seeds=args.seeds, progress=show,
                       workers=workers)
    return _report(result, time.monotonic() - started)


def _starting(agents: int, workers: int) -> str:
    """The line a training prints first: what starts, and the wait before its first step."""
    who = f"{agents} agents" if agents > 1 else "1 agent"
    where = f" in {workers} worker processes" if workers > 1 else ""
    return f"train: starting {who}{where} (loading torch and the envs takes a few seconds)…"


def _cmd_resume(args: argparse.Namespace) -> int:
    from lunar_dqn.io import rundir

    rundir.load_configs(Path(args.run_dir))  # no run there, or a corrupt one: refused before torch loads
    rundir.check_resumable(Path(args.run_dir))  # still training, or complete: the same
    started = time.monotonic()
    with TrainingProgress(not args.no_progress) as show, stopping.acknowledge(not args.no_progress):
        show.say(f"resume: continuing {args.run_dir} from its checkpoint (loading torch and the envs takes a few "
                 "seconds)…")
        from lunar_dqn.apps.train import resume

        result = resume(args.run_dir, progress=show)
    return _report(result, time.monotonic() - started)


def _report(result: Any, took_s: float) -> int:
    """Print a training's notes and results; ``took_s``: the command's own wall seconds (the run's
    ``wall_s`` counts its training only, without the start, the test and the files)."""
    for note in result.notes:
        print(_hints(note))
    if result.interrupted:
        print(f"interrupted: checkpoint saved in {result.run_dir}; continue with "
              f"`{command()} resume {result.run_dir}`")
        return EXIT_INTERRUPTED
    print(f"run directory: {result.run_dir}  ({took_s:.0f} s)")
    _print_tests(result.tests, result.diverged, _tested_weights(result.run_dir))
    for line in _landed(result):
        print(line)
    print(f"learning curve: {result.run_dir}/learning_curve.png; "
          f"a GIF of it: {command()} record {result.run_dir} --out {_free_name(Path(result.run_dir) / 'episodes.gif')}")
    return 0


def _landed(result: Any) -> list[str]:
    """In words, per tested agent: whether it landed (its test's mean reached the env's threshold,
    200 for LunarLander) and, where it did not, what to try next."""
    from lunar_dqn.io import rundir

    lines = []
    entries = rundir.read_test(result.run_dir)["agents"]
    outrun = [e for e in entries if e.get("stop_reason") == "outrun"]
    if outrun:
        first = next(e for e in entries if e.get("stop_reason") == "solved")
        lines.append(f"{len(entries)} agents in one population: agent {first['agent']} (seed {first['seed']}) was "
                     f"confirmed solved first, at {first['tested_env_step']:,} env steps, and is the one shipped "
                     f"and tested; the other {len(outrun)} stopped untested")
    for k, test in enumerate(result.tests):
        if test is None:
            continue
        who = "the lander" if len(result.tests) == 1 else f"agent {k}"
        episodes = int(test["trials"]) * int(test["episodes_per_trial"])
        over = f"a mean of {test['mean']:.1f} over {episodes:,} greedy test episodes on unseen seeds"
        if test["solved"]:
            lines.append(f"landed: {who} scored {over} ({test['solved_at']:g} or more counts as landed)")
        else:
            lines.append(f"not landed: {who} scored {over}, under the {test['solved_at']:g} that counts as landed; "
                         "try a higher cap (--set env_steps=400000), another seed (--seed 1), "
                         "or --preset strong (longer, about 12 min)")
    return lines


def _free_name(path: Path) -> Path:
    """``path``, or ``name-2.gif``, ``name-3.gif``, ... beside it: a hint's ``--out`` that record
    will not refuse as existing."""
    n = 2
    candidate = path
    while candidate.exists():
        candidate = path.with_name(f"{path.stem}-{n}{path.suffix}")
        n += 1
    return candidate


def _tested_weights(run_dir: Any) -> list[str]:
    """Per agent, which weights the final test used and, beside them, the last weights' periodic
    evaluation (from test.json and evaluations.csv), e.g. ``best evaluation at step 90,000 (mean
    247.6 on evaluation seeds); last weights: 42.9 at step 120,000``."""
    from lunar_dqn.io import rundir

    try:
        agents = rundir.read_test(run_dir)["agents"]
    except LunarDQNError:
        return []
    try:
        evaluations = rundir.read_evaluations(run_dir)
    except LunarDQNError:  # a damaged log: say which weights were tested all the same
        evaluations = {}
    out = []
    for k, entry in enumerate(agents):
        ev = evaluations.get(k, {"env_steps": [], "mean_reward": []})
        evals = [(int(s), float(m)) for s, m in zip(ev["env_steps"], ev["mean_reward"], strict=True)]
        step, last_step = int(entry.get("tested_env_step", -1)), int(entry.get("env_steps", -1))
        if entry.get("tested_weights", "last") == "last":
            out.append(f"last weights (step {last_step:,})")
            continue
        best = next((m for s, m in evals if s == step), None)
        if entry.get("stop_reason") == "solved":
            out.append(f"confirmed solve at step {step:,}, where training stopped (evaluation mean {best:.1f}, "
                       f"confirmation mean {float(entry['confirm_mean']):.1f} on other episodes)")
            continue
        text = f"best evaluation at step {step:,}" + (f" (mean {best:.1f} on evaluation seeds)" if best is not None
                                                       else "")
        if evals and evals[-1][0] == last_step:
            text += f"; last weights: {evals[-1][1]:.1f} at step {last_step:,}"
        elif evals:
            text += (f"; last weights (step {last_step:,}) not evaluated, the last evaluation: {evals[-1][1]:.1f} "
                     f"at step {evals[-1][0]:,}")
        out.append(text)
    return out


def _print_tests(tests: list[dict[str, Any] | None], diverged: list[bool], weights: list[str] | None = None) -> None:
    from lunar_dqn.core.stats import solved_text

    rows = [(k, t) for k, t in enumerate(tests) if t is not None]
    if rows:
        t0 = rows[0][1]
        trials = f"{t0['trials']} trial{'s' if t0['trials'] != 1 else ''}"
        print(f"test: {trials} x {t0['episodes_per_trial']} episodes, epsilon {t0['epsilon']:g}, "
              "seeds never used in training")
    for k, t in rows:
        trials = " ".join(f"{m:7.1f}" for m in t["trial_means"])
        print(f"agent {k}: mean {t['mean']:7.1f} ± {t['std']:5.1f}   >=200: {100 * t['share_at_least_200']:5.1f}%   "
              f"solved: {solved_text(t)}\n  trial means: {trials}")
        if weights and k < len(weights) and weights[k]:
            print(f"  tested weights: {weights[k]}")
    for k, d in enumerate(diverged):
        if d:
            print(f"agent {k}: diverged (loss not finite); not tested")
    if len(rows) > 1:
        import numpy as np

        from lunar_dqn.core.stats import bootstrap_ci, iqm

        means = np.array([t["mean"] for _, t in rows])
        lo, hi = bootstrap_ci(means)
        print(f"over {len(rows)} agents: IQM {iqm(means):.1f} (95% bootstrap CI {lo:.1f} to {hi:.1f}), "
              f"median {np.median(means):.1f}, min {means.min():.1f}, max {means.max():.1f}")


def _cmd_evaluate(args: argparse.Namespace) -> int:
    for name in ("trials", "episodes"):
        if getattr(args, name) < 1:
            raise config_mod.ConfigError(f"--{name} {getattr(args, name)} is invalid: expected at least 1")
    if not 0 <= args.epsilon <= 1:
        raise config_mod.ConfigError(f"--epsilon {args.epsilon} is invalid: expected a value in [0, 1]")
    if args.seed < 0:
        raise config_mod.ConfigError(f"--seed {args.seed} is invalid: expected a non-negative integer")
    model = _model(args)
    check_model(model, args.agent)  # a missing model, a wrong --agent: refused before torch loads (seconds)
    from lunar_dqn.apps.terminal import ProgressDisplay
    from lunar_dqn.core.evaluate import evaluate  # torch: only once the options are valid
    from lunar_dqn.io.checkpoint import load

    policy = load(model, agent=args.agent)
    total = args.trials * args.episodes * policy.num_agents
    with ProgressDisplay(total, "episode", not args.no_progress, desc="evaluate") as bar:
        bar.update(0)
        results = evaluate(policy, args.trials, args.episodes, args.epsilon, args.seed,
                           on_episode=lambda done, _total: bar.update(done))
    if args.json:
        print(json.dumps({"agents": results}))
    else:
        _print_tests(results, [False] * len(results))
    return 0


def _cmd_record(args: argparse.Namespace) -> int:
    check_output(args.out, args.force)  # before loading: a bad or used file name fails fast
    model = check_model(_model(args), args.agent)  # and before torch loads (seconds)
    from lunar_dqn.apps.terminal import ProgressDisplay
    from lunar_dqn.io.checkpoint import load
    from lunar_dqn.io.render import record

    policy = load(model, agent=args.agent)  # before the bar, as record's own checks: a refusal is one line
    bar = ProgressDisplay(args.episodes, "episode", not args.no_progress, desc="record")  # "0/1 episode (40%)"

    def show(episodes: float, note: str) -> None:
        if note:  # the rendering is done: the file is written next
            bar.close()
            if not args.no_progress:
                print(note, file=sys.stderr, flush=True)
        else:
            bar.update(episodes)

    with bar:
        done = record(policy, args.out, args.episodes, args.seed, args.epsilon, args.fps, overwrite=args.force,
                      on_progress=show)
    rewards = ", ".join(f"{r:.1f}" for r in done.rewards)
    print(f"wrote {done.path}: {done.frames} frames of {done.size[1]}x{done.size[0]}, episode rewards {rewards}")
    return 0


def _cmd_watch(args: argparse.Namespace) -> int:
    model = _model(args)  # a missing model first: the hint below names it
    check_model(model, args.agent)
    require_display(f"{command()} record {'--pretrained' if args.pretrained else model} "
                    f"--out {_free_name(Path('landing.gif'))}")
    from lunar_dqn.io.checkpoint import load
    from lunar_dqn.io.render import watch

    rewards = watch(load(model, agent=args.agent), args.episodes, args.seed)  # the display checked before loading
    print("episode rewards: " + ", ".join(f"{r:.1f}" for r in rewards))
    return 0


def _cmd_config(args: argparse.Namespace) -> int:
    if args.config_command == "presets":
        for name in config_mod.preset_names():
            print(f"{name:10s} {config_mod.preset_description(name)}")
        return 0
    configs = _resolve(args)
    if args.config_command == "explain":
        if len(configs) > 1:
            print(f"# agent 0 of the {len(configs)} agents in {args.config}")
        for key, value, text, unused in config_mod.explain(configs[0], args.key):
            shown = yaml.safe_dump({key: value}, default_flow_style=True, allow_unicode=True).strip()[1:-1]
            print(shown + (f"  (not used: {unused})" if unused else ""))
            print(f"    {text}")
        if args.key is None or args.key in ("num_envs", "train_every", "gradient_steps", "batch_size"):
            print(config_mod.regime(configs[0]))
        return 0
    data = configs[0].to_dict() if len(configs) == 1 else {"agents": [c.to_dict() for c in configs]}
    print(yaml.safe_dump(data, sort_keys=False), end="")
    return 0


_COMMANDS = {"train": _cmd_train, "evaluate": _cmd_evaluate, "resume": _cmd_resume, "config": _cmd_config,
             "record": _cmd_record, "watch": _cmd_watch, **EXPERIMENT_COMMANDS, **TUNE_COMMANDS}
