"""Experiment specs, grouping, statistics and the report's verdicts: no training here."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import run_cli

from lunar_dqn import jobs
from lunar_dqn.apps.experiments import runner
from lunar_dqn.apps.experiments.report import counts_line, summary_paragraph
from lunar_dqn.apps.experiments.specs import load_spec, shipped_names
from lunar_dqn.apps.experiments.verdicts import RunResult, VariantStats, alike_variants, check_finding, rank, winner
from lunar_dqn.apps.specfile import SpecError, format_value
from lunar_dqn.config import make_config
from lunar_dqn.core.stats import bootstrap_ci, iqm
from lunar_dqn.errors import RunDirError
from lunar_dqn.training.progress import Progress

ONE_PARAMETER = {
    "gamma": [0.87, 0.93, 0.96, 0.99, 0.995, 0.999],
    "epsilon_start": [0.01, 0.2, 0.5, 0.7, 0.9, 1.0],
    "epsilon_decay": [0.9, 0.95, 0.97, 0.99, 0.994, 0.998],
    "epsilon_min": [0.0, 0.01, 0.03, 0.05, 0.1, 0.2],
    "learning_rate": [1e-2, 1e-3, 5e-4, 1e-4, 5e-5, 1e-5],
    "memory_size": [100, 1000, 5000, 10000, 30000, 65536],
}
NETS = [(32, 16), (64, 32), (96, 48), (128, 64), (128, 64, 32), (192, 96), (256, 128), (256, 128, 64),
        (512, 256), (512, 256, 128)]


def test_every_shipped_spec_is_there():
    assert set(shipped_names()) == {"netsize", "replay", *ONE_PARAMETER, "sample_size", "modern"}
    assert [n for n in shipped_names() if not load_spec(n).paper] == ["modern"]


def test_netsize_is_the_papers_60_runs():
    runs = load_spec("netsize").expand()
    assert len(runs) == 60
    paper = make_config("paper")
    for net in NETS:
        mine = [r for r in runs if r.config.hidden_sizes == net]
        assert sorted(r.seed for r in mine) == list(range(6))
        assert {r.config.episodes for r in mine} == {2500 if net[0] == 512 else 2000}
        # everything but the network (and the two long budgets) is the paper's default
        for r in mine:
            assert r.config.replace(hidden_sizes=list(paper.hidden_sizes), episodes=2000, seed=0) == paper


@pytest.mark.parametrize("name", sorted(ONE_PARAMETER))
def test_one_parameter_grids_are_12_runs_with_the_papers_values(name: str):
    runs = load_spec(name).expand()
    assert len(runs) == 12
    assert sorted({getattr(r.config, name) for r in runs}) == sorted(ONE_PARAMETER[name])
    paper = make_config("paper")
    for r in runs:
        assert r.seed in (0, 1)
        assert r.config.replace(**{name: getattr(paper, name)}, seed=0) == paper


def test_replay_sample_size_and_modern():
    replay = load_spec("replay").expand()
    assert len(replay) == 12
    off = [r.config for r in replay if r.variant == "no replay"]
    assert len(off) == 6 and all((c.memory_size, c.batch_size, c.learning_starts) == (32, 32, 32) for c in off)
    assert all(r.config.replace(seed=0) == make_config("paper") for r in replay if r.variant == "replay")
    sample = load_spec("sample_size").expand()
    assert len(sample) == 4 and sorted(r.config.batch_size for r in sample) == [32, 32, 64, 64]
    modern = load_spec("modern").expand(seeds=1)
    assert modern[0].config == make_config("paper") and modern[-1].config == make_config("default")
    # one change at a time: each step differs from the one before it, and keeps its changes
    assert modern[1].config.target_update == 500 and not modern[1].config.double_dqn
    assert modern[2].config.double_dqn and modern[2].config.target_update == 500
    assert modern[3].config.loss == "huber" and modern[4].config.truncation == "bootstrap"


def test_seeds_and_set_override():
    runs = load_spec("gamma").expand(seeds=3, overrides={"episodes": 10, "hidden_sizes": [16, 16]})
    assert len(runs) == 18 and sorted({r.seed for r in runs}) == [0, 1, 2]
    assert all(r.config.episodes == 10 and r.config.hidden_sizes == (16, 16) for r in runs)
    # --set wins over a variant's own values too (netsize's 2500-episode exception)
    assert {r.config.episodes for r in load_spec("netsize").expand(overrides={"episodes": 5})} == {5}
    with pytest.raises(SpecError, match="varies gamma"):
        load_spec("gamma").expand(overrides={"gamma": 0.9})
    with pytest.raises(SpecError, match="--seeds"):
        load_spec("gamma").expand(seeds=0)
    with pytest.raises(SpecError, match="same config"):  # no-replay collapses onto replay
        load_spec("replay").expand(overrides={"memory_size": 32, "batch_size": 32, "learning_starts": 32})


def test_variant_seeds_give_one_variant_more_seeds_and_the_others_keep_theirs():
    runs = load_spec("learning_rate").expand(seeds=3, variant_seeds={"5e-4": 5})
    per = {label: [r.seed for r in runs if r.variant == label] for label in dict.fromkeys(r.variant for r in runs)}
    assert per["5e-4"] == [0, 1, 2, 3, 4] and all(seeds == [0, 1, 2] for label, seeds in per.items() if label != "5e-4")
    plain = {r.id for r in load_spec("learning_rate").expand(seeds=3)}
    assert plain < {r.id for r in runs} and len(runs) == len(plain) + 2  # the same runs, and two more
    assert [r.seed for r in load_spec("gamma").expand(variant_seeds={"0.99": 1}) if r.variant == "0.99"] == [0]
    with pytest.raises(SpecError, match="no variant '0.0005'.*5e-4"):
        load_spec("learning_rate").expand(variant_seeds={"0.0005": 5})
    with pytest.raises(SpecError, match="single experiment"):
        runner.plan([load_spec("gamma"), load_spec("learning_rate")], variant_seeds={"5e-4": 5})


def test_run_ids_are_content_hashes_shared_across_experiments():
    gamma = {(r.variant, r.seed): r.id for r in load_spec("gamma").expand()}
    netsize = {(r.variant, r.seed): r.id for r in load_spec("netsize").expand()}
    assert gamma[("0.99", 0)] == netsize[("256/128", 0)] == load_spec("gamma").expand()[6].id
    assert len(set(gamma.values())) == 12 and all(len(i) == 12 for i in gamma.values())


def test_grouping_never_mixes_shapes_and_bounds_sizes():
    specs = [load_spec(n) for n in shipped_names()]
    the_plan = runner.plan(specs, population_size=12, workers=2)
    runs = [r for pop in the_plan.populations for r in pop]
    assert sorted(r.id for r in runs) == sorted(r.id for r in the_plan.runs)  # every run once
    assert len(the_plan.runs) < the_plan.total  # runs shared between experiments train once
    for pop in the_plan.populations:
        assert 1 <= len(pop) <= 12
        assert len({jobs.shape_key(r.config) for r in pop}) == 1
    # the 12 runs of gamma share one shape: split in two for 2 workers, in four for 4
    gamma = load_spec("gamma")
    assert [len(p) for p in runner.plan([gamma], workers=2).populations] == [6, 6]
    assert [len(p) for p in runner.plan([gamma], population_size=5, workers=1).populations] == [4, 4, 4]
    assert len(runner.plan([gamma], workers=20).populations) == 12
    netsize = runner.plan([load_spec("netsize")], workers=1).populations
    assert len(netsize) == 10 and all(len(p) == 6 for p in netsize)


@pytest.mark.parametrize(("text", "fragment"), [
    ("axes: {gamma: [0.9]}\nbogus: 1\n", "unknown key 'bogus'"),
    ("axes: {gamma: 0.9}\n", "non-empty list"),
    ("axes: {gamma: [0.9, 2.0]}\n", "gamma=2.0 is invalid"),
    ("axes: {gamma: [0.9]}\nfindings: [{claim: x, best: ['0.5']}]\n", "unknown variant '0.5'"),
    ("axes: {gamma: [0.9]\n", "not valid YAML"),
    ("seeds: 0\n", "seeds=0"),
    ("axes: {seed: [1, 2]}\n", "seed cannot be an axis"),
])
def test_bad_specs_say_what_is_wrong(tmp_path: Path, text: str, fragment: str):
    path = tmp_path / "spec.yaml"
    path.write_text(text)
    with pytest.raises(SpecError, match=fragment.replace("[", r"\[").replace("(", r"\(")):
        load_spec(path)


def test_unknown_spec_names_the_shipped_ones():
    with pytest.raises(SpecError, match="netsize"):
        load_spec("nonexistent")


def test_labels():
    assert format_value([256, 128]) == "256/128"
    assert [format_value(v) for v in ONE_PARAMETER["learning_rate"]] == ["0.01", "1e-3", "5e-4", "1e-4", "5e-5",
                                                                         "1e-5"]
    assert format_value(1.0) == "1" and format_value(0.995) == "0.995" and format_value(True) == "true"


# ---------------------------------------------------------------------------------------------
# statistics against hand-computed values


def test_iqm_by_hand():
    assert iqm(np.arange(1, 9)) == pytest.approx(4.5)          # mean of 3, 4, 5, 6
    # n = 6: quartiles at 1.5 and 4.5, so 2 and 5 count half: (0.5*2 + 3 + 4 + 0.5*5) / 3
    assert iqm(np.array([6, 1, 5, 2, 4, 3])) == pytest.approx(3.5)
    assert iqm(np.array([0.0, 100.0, 1.0, 2.0])) == pytest.approx(1.5)   # middle two of 0, 1, 2, 100
    assert iqm(np.array([7.0])) == 7.0


def test_bootstrap_ci_by_hand():
    # two seeds 0 and 10: resamples (0,0), (0,10), (10,0), (10,10) have IQM 0, 5, 5, 10, so the
    # 2.5% and 97.5% quantiles of the bootstrap distribution are 0 and 10
    lo, hi = bootstrap_ci(np.array([0.0, 10.0]), resamples=4000)
    assert (lo, hi) == (0.0, 10.0)
    lo, hi = bootstrap_ci(np.array([0.0, 10.0]), confidence=0.4, resamples=20000)   # 30% .. 70% quantiles: 5
    assert (lo, hi) == (5.0, 5.0)
    assert bootstrap_ci(np.full(6, 3.0)) == (3.0, 3.0)
    assert all(np.isnan(bootstrap_ci(np.array([1.0]))))


def _variant(label: str, tests: list[float | None], solve: list[float] | None = None) -> VariantStats:
    solve = solve or [np.inf] * len(tests)
    runs = [RunResult(f"{label}{i}", i, t, [], np.zeros(0), np.zeros(0), np.nan, s, s * 300, 1.0, 0, t is None)
            for i, (t, s) in enumerate(zip(tests, solve, strict=True))]
    return VariantStats(label, runs, len(tests))


def test_every_finding_kind_a_spec_takes_has_one_verdict_rule():
    from lunar_dqn.apps.experiments import specs, verdicts

    assert set(verdicts.VERDICTS) == set(specs.FINDING_KINDS)


def test_findings_are_checked_from_the_numbers():
    v = [_variant("a", [250.0, 260.0, 255.0], [800, 900, 850]),
         _variant("b", [100.0, 120.0, 110.0], [1500, np.inf, 1600]),
         _variant("c", [None, -100.0, -90.0, -95.0]), _variant("d", [300.0, 302.0, 305.0])]
    assert winner(v).label == "d"
    assert check_finding({"claim": "", "best": ["a", "d"]}, v)[0] == "holds"
    assert check_finding({"claim": "", "best": ["b"]}, v)[0] == "does not hold"
    assert check_finding({"claim": "", "solved": ["a"]}, v)[0] == "holds"
    assert check_finding({"claim": "", "solved": ["a", "b"]}, v)[0] == "does not hold"
    assert check_finding({"claim": "", "never_solved": ["c"]}, v)[0] == "holds"
    assert check_finding({"claim": "", "never_solved": ["a"]}, v)[0] == "does not hold"
    assert check_finding({"claim": "", "better": [["a", "b"], ["b", "c"]]}, v)[0] == "holds"
    assert check_finding({"claim": "", "better": ["c", "b"]}, v)[0] == "does not hold"
    assert check_finding({"claim": "", "faster": ["a", "b"]}, v)[0] == "holds"
    assert check_finding({"claim": "", "faster": ["b", "a"]}, v)[0] == "does not hold"
    assert check_finding({"claim": "", "faster": ["c", "d"]}, v)[0] == "cannot tell"   # neither reached 200
    assert check_finding({"claim": "", "similar": ["a", "b"]}, v)[0] == "does not hold"
    verdict, evidence = check_finding({"claim": "", "best": ["a"]}, [_variant("a", [])])
    assert verdict == "cannot tell" and "no completed runs" in evidence


def test_no_verdict_without_enough_seeds_or_with_ties():
    """The issue's case: six variants of one seed each, all tied at -953.6."""
    labels = ["0.87", "0.93", "0.96", "0.99", "0.995", "0.999"]
    v = [_variant(label, [-953.6]) for label in labels]
    best, why = rank(v)
    assert best is None and "3 seeds" in why
    for finding in ({"solved": ["0.99", "0.995"]}, {"never_solved": ["0.87", "0.93", "0.96"]},
                    {"best": ["0.99"]}, {"better": ["0.99", "0.87"]}, {"similar": ["0.99", "0.87"]}):
        verdict, evidence = check_finding({"claim": "", **finding}, v)
        assert verdict == "cannot tell" and "at least 3 seeds" in evidence, (finding, evidence)
    tied = [_variant(label, [-953.6, -953.6, -953.6]) for label in labels]
    best, why = rank(tied)
    assert best is None and "tied" in why
    assert check_finding({"claim": "", "better": ["0.99", "0.87"]}, tied)[0] == "cannot tell"
    assert check_finding({"claim": "", "best": ["0.99"]}, tied)[0] == "cannot tell"
    paragraph = summary_paragraph("gamma", {"paper": True, "findings": []}, v)
    assert paragraph[0].startswith("Winner: **cannot tell**")


def test_intervals_that_overlap_the_threshold_or_each_other_cannot_tell():
    v = [_variant("a", [150.0, 250.0, 260.0]), _variant("b", [140.0, 230.0, 240.0]),
         _variant("c", [-50.0, -40.0, 10.0])]
    assert check_finding({"claim": "", "solved": ["a"]}, v)[0] == "cannot tell"      # interval straddles 200
    assert check_finding({"claim": "", "better": ["a", "b"]}, v)[0] == "cannot tell"  # intervals overlap
    assert check_finding({"claim": "", "better": ["a", "c"]}, v)[0] == "holds"
    assert check_finding({"claim": "", "best": ["a"]}, v)[0] == "cannot tell"
    assert winner(v) is None
    assert check_finding({"claim": "", "similar": ["a", "b"]}, v)[0] == "holds"


def test_the_header_counts_what_was_trained():
    v = [_variant(label, [-953.6]) for label in ["0.87", "0.93", "0.96", "0.99", "0.995", "0.999"]]
    for x in v:
        x.expected = 2
    assert counts_line(v) == "6 runs completed (of 12 planned): 6 variants × 1 seed."
    assert counts_line([_variant("a", [1.0, 2.0]), _variant("b", [3.0, None])]) == \
        "4 runs completed: 2 variants × 2 seeds, 1 diverged."


# ---------------------------------------------------------------------------------------------
# the command line (no training)


def cli(*args: str) -> subprocess.CompletedProcess[str]:
    return run_cli(*args)  # in this process: test_cli.py covers the entry point


def test_cli_list_and_plan():
    listed = cli("experiment", "list")
    assert listed.returncode == 0 and "netsize" in listed.stdout and " 60 runs" in listed.stdout
    for line in listed.stdout.splitlines():
        assert line.count("runs") == 1, line   # the count once, not again from the description
    planned = cli("experiment", "plan", "gamma", "--workers", "2", "--set", "episodes=20")
    assert planned.returncode == 0, planned.stderr
    lines = planned.stdout.strip().splitlines()
    assert lines[-2] == "12 runs in 2 populations" and lines[-1].startswith("estimate: about ")
    assert sum(" seed " in line for line in lines) == 12 and "0.999" in planned.stdout
    # the tests apart: 12 runs x 1,000 episodes x 200-1,000 steps x 72 µs over 2 workers
    assert lines[-1].endswith("The tests add about 86 s (landers that land) to about 7 min (landers that hover "
                              "to the time limit)")


@pytest.mark.parametrize(("args", "fragment"), [
    (["experiment", "plan", "nope"], "no experiment 'nope'"),
    (["experiment", "plan", "gamma", "--set", "gamma=0.5"], "varies gamma"),
    (["experiment", "plan", "gamma", "--seeds", "0"], "--seeds 0"),
    (["experiment", "report", "/nonexistent-dir"], "holds no experiment"),
])
def test_cli_bad_input_is_one_line_and_exit_2(args: list[str], fragment: str):
    result = cli(*args)
    assert result.returncode == 2
    assert fragment in result.stderr and len(result.stderr.strip().splitlines()) == 1


def test_a_refused_rerun_says_which_options_changed(tmp_path: Path):
    spec = load_spec("gamma")
    runner.record(tmp_path, runner.plan([spec], seeds=2, overrides={"episodes": 5}).experiments)
    with pytest.raises(RunDirError, match=r"--seeds 2 → 3; --set episodes: 5 → 10"):
        runner.record(tmp_path, runner.plan([spec], seeds=3, overrides={"episodes": 10}).experiments)
    with pytest.raises(RunDirError, match=r"--set episodes: 5 → unset"):
        runner.record(tmp_path, runner.plan([spec], seeds=2).experiments)


def test_ray_backend_without_ray_says_how_to_install(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    from lunar_dqn.errors import LunarDQNError

    with pytest.raises(LunarDQNError, match=r"pip install 'lunar-dqn\[ray\]'"):
        runner.run_experiments([load_spec("gamma")], tmp_path / "x", backend="ray")
    assert not (tmp_path / "x").exists()


def _curves_variant(label: str, seeds: int = 3, episodes: int = 7) -> VariantStats:
    rng = np.random.default_rng(len(label))
    runs = [RunResult(f"{label}{i}", i, float(rng.normal(100, 30)), [list(rng.normal(100, 30, 5))],
                      rng.normal(-100, 50, episodes), np.arange(1, episodes + 1) * 100.0, -90.0, np.inf, np.inf,
                      1.0, 700, False) for i in range(seeds)]
    return VariantStats(label, runs, seeds)


def test_variants_whose_runs_trained_alike_are_named_as_no_seeds_can_tell_them_apart():
    """ε_min 0 and 0.01 at the paper's per-episode decay: ε never falls below 0.018 in 2,000
    episodes, so the two train alike; the report says so rather than leave a tie to more seeds."""
    a, b, c = _curves_variant("0"), _curves_variant("0"), _curves_variant("0")
    b.label, c.label = "0.01", "0.2"
    for r in c.runs[1:]:
        r.train_rewards = r.train_rewards + 1.0                      # two of three seeds differ
    d = _curves_variant("0")
    d.label, d.runs = "0.03", d.runs[:2]
    d.runs[1].test_rewards = [[0.0]]                                 # one test episode differs
    e = _curves_variant("0")
    e.label = "0.05"
    for r in e.runs:
        r.seed += 10                                                 # no seed in common
    assert alike_variants([a, b, c, d, e]) == [("0", "0.01", [0, 1, 2])]
    empty = [_variant("x", [1.0]), _variant("y", [1.0])]             # no training episodes: not evidence
    assert alike_variants(empty) == []
    paragraph = summary_paragraph("epsilon_min", {"paper": True, "findings": []}, [a, b, c])
    assert any(line.startswith("Trained alike: 0 and 0.01") and "(0, 1, 2)" in line for line in paragraph)
    assert not any("Trained alike" in line for line in summary_paragraph("x", {}, [a, c]))


def test_report_figures_keep_legends_off_the_data_whole_ticks_and_no_repeated_title(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    from lunar_dqn.apps.experiments import report

    figures = []
    monkeypatch.setattr(report, "save_figure", lambda fig, path, **_: figures.append(fig))
    variants = [_curves_variant(label) for label in ("no replay, 0.9", "no replay, 0.99", "replay, 0.9")]
    caption = "Fig 1 — A tiny experiment: replay, 0.99, a run's training and test rewards"
    assert report.fig_run_curve(variants[0], caption, tmp_path / "a.png")
    assert report.fig_box(variants, [], caption, tmp_path / "b.png")
    assert report.fig_mean_curves(variants, caption, tmp_path / "c.png")
    for fig in figures:
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        texts = [t.get_text() for t in fig.findobj(lambda a: hasattr(a, "get_text") and not hasattr(a, "get_lines"))]
        assert not any(caption in t for t in texts)   # the caption sits under the figure in the report, once
        legends = fig.legends + [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
        for ax in fig.axes:
            for legend in legends:
                assert not ax.get_window_extent(renderer).overlaps(legend.get_window_extent(renderer))
    for fig in (figures[0], figures[2]):   # episode axes (training and the test's top axis)
        for ax in fig.axes:
            assert all(float(t).is_integer() for t in ax.get_xticks()), ax.get_xticks()
    import matplotlib.pyplot as plt

    for fig in figures:
        plt.close(fig)


def test_the_experiment_progress_writes_plain_lines_off_a_terminal(capsys: pytest.CaptureFixture[str]):
    bar = runner._Bar(total=4, done=1, steps=3000, enabled=True)
    bar.new_batch({0: 2})
    bar.training(0, Progress(env_steps=500, done_units=50, total_units=100))
    bar.finished(0, 1000)
    bar.close()
    lines = capsys.readouterr().err.splitlines()
    assert lines[0].startswith("1.0/4 runs (25%)") and lines[0].endswith("| env steps 3,000")
    assert lines[-1].startswith("3.0/4 runs (75%)") and "env steps 4,000" in lines[-1]
    off = runner._Bar(total=4, done=0, steps=0, enabled=False)
    off.training(0, Progress(env_steps=5, done_units=1, total_units=2))
    off.close()
    assert capsys.readouterr().err == ""


def test_a_report_of_a_short_run_names_its_overrides_and_the_episodes_its_mean_covers(tmp_path: Path):
    """An experiment run with --set episodes=30 is not the paper's: its title says so, and its
    training mean is over the last 30 episodes, not 100."""
    import json

    import yaml

    from lunar_dqn.apps.experiments.report import write_report
    from lunar_dqn.io import rundir

    out = tmp_path / "exp"
    runs = []
    for variant in ("0.9", "0.99"):
        for seed in (0, 1):
            run_id = f"{variant}-{seed}"
            folder = out / "runs" / run_id
            folder.mkdir(parents=True)
            rows = [",".join(rundir.EPISODE_COLUMNS)] + [f"0,{e},{50 * (e + 1)},{-100 + e},50,0.5,0.1,{e}"
                                                         for e in range(30)]
            (folder / rundir.EPISODES).write_text("\n".join(rows) + "\n")
            (folder / rundir.TEST).write_text(json.dumps({"agents": [{
                "agent": 0, "mean": -50.0 + seed, "rewards": [[-50.0]], "env_steps": 1500, "trials": 1,
                "episodes_per_trial": 1, "epsilon": 0.0}]}))
            runs.append({"id": run_id, "variant": variant, "seed": seed})
    (out / "experiment.yaml").write_text(yaml.safe_dump({"experiments": {"gamma": {
        "title": "Discount factor (gamma)", "seeds": 2, "set": {"episodes": 30}, "spec": {}, "runs": runs}}}))
    report = write_report(out)["markdown"].read_text()
    assert "## Discount factor (gamma) (with --set episodes=30)" in report
    assert "last 30 train (IQM)" in report and "last 30 training mean" in report
    assert "last 100" not in report and "last-100" not in report


def test_the_plan_estimate_comes_from_the_measured_rates():
    from lunar_dqn.apps.experiments import estimate
    from lunar_dqn.config import make_config

    twelve = [make_config("paper", overrides={"env_steps": 22_070, "episodes": None, "seed": s}) for s in range(12)]
    assert estimate.population_seconds(twelve) == pytest.approx(22_070 * 12 / 2207)   # 120 s at 2,207 agent-steps/s
    one = twelve[:1]
    assert estimate.population_seconds(one) == pytest.approx(22_070 / 804)            # one agent alone: 804 /s
    assert estimate.plan_seconds([twelve, twelve], 2) == pytest.approx(120 / 0.99)
    assert estimate.plan_seconds([twelve, twelve], 1) == pytest.approx(240)
    odd = make_config("paper", overrides={"hidden_sizes": [250, 130]})               # nearest measured: 256/128
    assert estimate.rate(odd.hidden_sizes, 12) == 2207
    assert estimate.env_steps(make_config("paper")) == pytest.approx(2000 * 424.24, rel=1e-3)
    assert [estimate.describe(s) for s in (45, 720, 27_000)] == ["about 45 s", "about 12 min", "about 7.5 h"]
    listed = cli("experiment", "plan", "gamma", "--workers", "2")
    assert listed.returncode == 0
    assert listed.stdout.splitlines()[-1].startswith("estimate: about 39 min of training on 2 workers, from the rates")


def test_a_partial_experiment_names_no_winner_and_no_best():
    """Half of gamma's variants trained (the reproduction commits runs as they finish): the best
    so far is no winner, since the best variant may be one not yet run."""
    done = [_variant(label, [-100.0 + 20 * i, -98.0 + 20 * i, -97.0 + 20 * i])
            for i, label in enumerate(["0.87", "0.93"])]
    waiting = [VariantStats(label, [], 3) for label in ["0.99", "0.999"]]
    best, why = rank(done + waiting)
    assert best is None and "0.99: 0 of 3" in why
    verdict, evidence = check_finding({"claim": "", "best": ["0.93"]}, done + waiting)
    assert verdict == "cannot tell" and "not every variant has finished" in evidence
    assert rank(done)[0].label == "0.93"  # all finished: the rule of intervals decides
    assert check_finding({"claim": "", "never_solved": ["0.87", "0.93"]}, done + waiting)[0] == "holds"


def test_the_report_quotes_what_the_paper_says_of_each_shipped_paper_experiment():
    from lunar_dqn.apps.experiments.specs import load_spec

    for name in ("replay", "netsize", "gamma", "epsilon_start", "epsilon_decay", "epsilon_min", "learning_rate",
                 "memory_size", "sample_size"):
        spec = load_spec(name)
        assert spec.raw["paper_says"], name
        lines = summary_paragraph(name, spec.raw, [_variant(label, []) for label, _ in spec.variants])
        assert f"The paper says: “{spec.raw['paper_says']}”" in lines, name


def test_a_table_says_when_seeds_are_too_few_for_an_interval():
    from lunar_dqn.apps.experiments.report import table_rows

    rows = table_rows([_variant("one", [10.0]), _variant("two", [10.0, 20.0]), _variant("three", [10.0, 20.0, 30.0])])
    assert rows[0][2] == "10.0 (1 seed: no interval)"
    assert rows[1][2].endswith("(2 seeds: their range, not an interval)")
    assert rows[2][2].startswith("20.0 [") and rows[2][2].endswith("]")


def test_a_claim_too_few_seeds_can_judge_says_what_its_runs_show():
    """The paper ran 2 seeds: no verdict, but the report says how many of those runs agree."""
    v = [_variant("0.99", [270.0, 278.0]), _variant("0.995", [262.0, 150.0]),
         _variant("0.96", [-52.0, -43.0]), _variant("0.999", [None, None])]
    verdict, evidence = check_finding({"claim": "", "solved": ["0.99", "0.995"]}, v)
    assert verdict == "cannot tell"
    assert evidence.endswith("what the runs there are show: 3 of 4 tested runs at or above 200")
    verdict, evidence = check_finding({"claim": "", "never_solved": ["0.96", "0.999"]}, v)
    assert verdict == "cannot tell"
    assert evidence.endswith("4 of 4 runs never reached 200, in training or the test (2 diverged)")
    verdict, evidence = check_finding({"claim": "", "better": ["0.99", "0.96"]}, v)
    assert verdict == "cannot tell" and "what the runs" not in evidence  # a comparison: no run-by-run count


def test_a_diverged_run_counts_as_a_seed_that_never_solved():
    """γ = 0.999 and α = 1e-2 at full scale: 3 seeds each, most diverged (stopped, no test). For
    "never solved" a diverged run is a seed that did not work; every other claim counts tested seeds."""
    v = [_variant("0.999", [None, None, -120.0]), _variant("0.01", [None, None, None]),
         _variant("0.99", [None, 270.0, 275.0])]
    verdict, evidence = check_finding({"claim": "", "never_solved": ["0.999", "0.01"]}, v)
    assert verdict == "holds", evidence
    assert "0.999: IQM -120.0 (1 seed: no interval), best test mean -120.0, 2 of 3 diverged, 0/3 reached 200" \
        in evidence
    assert "0.01: no test, 3 of 3 diverged, 0/3 reached 200 in training" in evidence
    reached = [_variant("x", [None, None, -50.0], [900, np.inf, np.inf])]  # reached 200, then diverged: it worked
    assert check_finding({"claim": "", "never_solved": ["x"]}, reached)[0] == "does not hold"
    verdict, evidence = check_finding({"claim": "", "never_solved": ["y"]}, [_variant("y", [None, -80.0])])
    assert verdict == "cannot tell" and "(y: 2)" in evidence
    verdict, evidence = check_finding({"claim": "", "solved": ["0.99"]}, v)
    assert verdict == "cannot tell" and "(0.99: 2)" in evidence
    assert rank(v)[0] is None and "0.99: 2" in rank(v)[1]


def test_the_report_counts_the_256_128_runs_that_hover_in_part_of_their_test(tmp_path):
    from lunar_dqn.apps.experiments.report import RUNS, _hovering
    from lunar_dqn.apps.experiments.verdicts import load_run
    from lunar_dqn.io import rundir

    runs = []
    for i, (hidden, share) in enumerate([([256, 128], 0.0), ([256, 128], 0.036), ([256, 128], None), ([64, 32], 0.5)]):
        folder = tmp_path / RUNS / f"r{i}"
        folder.mkdir(parents=True)
        rundir.save_configs(folder, [make_config("paper", overrides={"hidden_sizes": hidden, "seed": i})])
        agent = {"agent": 0, "seed": i, "diverged": False, "mean": 250.0, "rewards": [[250.0]]}
        if share is not None:
            agent.update(time_limit=1000, at_time_limit=share)
        rundir.write_json(folder / rundir.TEST, {"wall_s": 1.0, "agents": [agent]})
        (folder / rundir.EPISODES).write_text(",".join(rundir.EPISODE_COLUMNS) + "\n")
        runs.append(load_run(folder, i))
    text = _hovering(tmp_path, runs)
    assert "of the 2 tested 256/128 runs whose test kept its episode lengths, 0 ran 5% or more of their test " \
           "episodes to the time limit and 1 at least one; of the 2 whose test solved, 0 hovered in 5% or more " \
           "(the paper's logs: 1 in 11 hovered in part of the test); 1 run tested before test.json kept" in text


def test_an_experiment_that_fails_to_start_leaves_its_directory_as_it_was(tmp_path: Path,
                                                                         monkeypatch: pytest.MonkeyPatch):
    from lunar_dqn.errors import LunarDQNError

    def unreachable(*_args, **_kwargs):
        raise LunarDQNError("cannot connect to Ray at nowhere")
        yield  # a generator, as a backend's run is

    monkeypatch.setattr(jobs.LocalBackend, "run", unreachable)  # as Ray fails to connect
    spec = [load_spec("gamma")]
    with pytest.raises(LunarDQNError, match="cannot connect"):
        runner.run_experiments(spec, tmp_path / "new", workers=1)
    assert not (tmp_path / "new").exists()
    held = tmp_path / "held"
    held.mkdir()
    (held / runner.MANIFEST).write_text("experiments: {}\n")  # an experiment directory used before
    with pytest.raises(LunarDQNError, match="cannot connect"):
        runner.run_experiments(spec, held, workers=1)
    assert [p.name for p in held.iterdir()] == [runner.MANIFEST]
    assert (held / runner.MANIFEST).read_text() == "experiments: {}\n"


def test_a_run_solves_at_the_episode_whose_100_episode_mean_first_reaches_200(tmp_path):
    from lunar_dqn.apps.experiments.verdicts import load_run
    from lunar_dqn.io import rundir

    rewards = [150.0] * 60 + [250.0] * 200  # the mean over episodes k-99..k is 90 + k: 200 first at k = 110
    rundir.save_configs(tmp_path, [make_config("paper", overrides={"seed": 0})])
    rundir.write_json(tmp_path / rundir.TEST, {"wall_s": 1.0, "agents": [
        {"agent": 0, "seed": 0, "diverged": False, "mean": 250.0, "rewards": [[250.0]], "env_steps": 2500}]})
    rows = [",".join(rundir.EPISODE_COLUMNS)] + [f"0,{i + 1},{10 * (i + 1)},{r},10,0.1,0.0,0,{i}.0"
                                                for i, r in enumerate(rewards)]
    (tmp_path / rundir.EPISODES).write_text("\n".join(rows) + "\n")
    run = load_run(tmp_path, 0)
    assert (run.solve_episode, run.solve_steps) == (110.0, 1100.0)
    assert run.last100 == 250.0 and run.test_mean == 250.0 and run.env_steps == 2500


def test_the_headline_counts_each_paper_finding_once_by_its_verdict():
    """The report's (and the README's) headline: every finding of every paper experiment, by
    verdict; an experiment of one's own is not the paper's and is left out."""
    from lunar_dqn.apps.experiments.report import findings_headline, paper_findings

    v = [_variant("a", [260.0, 270.0, 280.0]), _variant("b", [-50.0, -40.0, -30.0]), _variant("c", [250.0])]
    paper = {"paper": True, "findings": [{"claim": "a solves", "solved": ["a"]},
                                         {"claim": "b solves", "solved": ["b"]},
                                         {"claim": "b never solves", "never_solved": ["b"]},
                                         {"claim": "c solves", "solved": ["c"]}]}
    own = {"findings": [{"claim": "a solves too", "solved": ["a"]}]}
    data = {"x": {"entry": {"title": "X", "spec": paper}, "variants": v},
            "y": {"entry": {"title": "Y", "spec": own}, "variants": v}}
    headline, counts = findings_headline(data)
    assert counts == {"holds": 2, "does not hold": 1, "cannot tell": 1}
    assert headline == "Of the paper's 4 findings, 2 hold here, 1 does not hold and 1 cannot tell."
    assert paper_findings(data) == [("X", "a solves", "holds"), ("X", "b solves", "does not hold"),
                                    ("X", "b never solves", "holds"), ("X", "c solves", "cannot tell")]
    one = {"x": {"entry": {"spec": {"paper": True, "findings": paper["findings"][1:2]}}, "variants": v}}
    assert findings_headline(one)[0] == "Of the paper's 1 finding, 0 hold here, 1 does not hold and 0 cannot tell."
    assert findings_headline({"y": data["y"]}) == ("", {})


def _fake_run(out: Path, run_id: str, seed: int, hidden: list[int], test: float, rewards: list[float]) -> None:
    """A finished run as docs/reproduction/ keeps it: config.yaml, episodes.csv and test.json."""
    import json

    from lunar_dqn.io import rundir

    folder = out / "runs" / run_id
    folder.mkdir(parents=True)
    rundir.save_configs(folder, [make_config("paper", overrides={"seed": seed, "hidden_sizes": hidden})])
    rows = [",".join(rundir.EPISODE_COLUMNS)] + [f"0,{e + 1},{300 * (e + 1)},{r},300,0.1,0.0,0,{e}.0"
                                                for e, r in enumerate(rewards)]
    (folder / rundir.EPISODES).write_text("\n".join(rows) + "\n")
    (folder / rundir.TEST).write_text(json.dumps({"wall_s": 1.0, "agents": [{
        "agent": 0, "seed": seed, "diverged": False, "mean": test, "rewards": [[test]], "env_steps": 300 * len(rewards),
        "trials": 1, "episodes_per_trial": 1, "epsilon": 0.0}]}))


def _fake_experiments(out: Path) -> None:
    """Two paper experiments (the network sizes, 3 seeds of 256/128 and 512/256; γ with 2 seeds)
    and one of one's own, their findings judged: 2 hold, 1 does not, 1 cannot tell (too few seeds)."""
    import yaml

    solving = [150.0] * 60 + [250.0] * 90   # the 100-episode mean first reaches 200 at episode 110
    experiments = {}
    for name, spec, variants in (
            ("netsize", {"paper": True, "findings": [
                {"claim": "256/128 solves", "solved": ["256/128"]},
                {"claim": "512/256 solves", "solved": ["512/256"]},
                {"claim": "256/128 beats 512/256", "better": [["256/128", "512/256"]]}]},
             {"256/128": ([256, 128], [270.0, 275.0, 280.0], solving), "512/256": ([512, 256], [-50.0, -40.0, -30.0],
                                                                                  [-50.0] * 150)}),
            ("gamma", {"paper": True, "findings": [{"claim": "0.99 solves", "solved": ["0.99"]}]},
             {"0.99": ([64, 64], [260.0, 265.0], solving)}),
            ("mine", {"findings": [{"claim": "mine solves", "solved": ["x"]}]},
             {"x": ([64, 64], [260.0, 265.0, 270.0], solving)})):
        runs = []
        for label, (hidden, tests, rewards) in variants.items():
            for seed, test in enumerate(tests):
                run_id = f"{name}-{label.replace('/', '_')}-{seed}"
                _fake_run(out, run_id, seed, hidden, test, rewards)
                runs.append({"id": run_id, "variant": label, "seed": seed})
        experiments[name] = {"title": name.title(), "seeds": len(tests), "spec": spec, "runs": runs}
    manifest = yaml.safe_dump({"experiments": experiments}, sort_keys=False, allow_unicode=True)
    (out / "experiment.yaml").write_text(manifest)


def test_collect_reads_each_variants_runs_with_their_seeds_or_says_what_is_missing(tmp_path: Path):
    from lunar_dqn.apps.experiments.verdicts import collect

    _fake_experiments(tmp_path)
    found = collect(tmp_path)
    assert list(found) == ["netsize", "gamma", "mine"]
    variants = found["netsize"]["variants"]
    assert [(v.label, [r.seed for r in v.runs], v.expected) for v in variants] == [
        ("256/128", [0, 1, 2], 3), ("512/256", [0, 1, 2], 3)]
    assert [r.solve_episode for r in variants[0].runs] == [110.0] * 3
    with pytest.raises(RunDirError, match=r"^\S+ holds no experiment \(experiment.yaml missing\); give a "
                                          r"directory made by `lunar-dqn experiment run` or `lunar-dqn reproduce`$"):
        collect(tmp_path / "runs")


def test_the_report_opens_with_a_figure_of_the_papers_findings_that_counts_as_its_headline(tmp_path: Path):
    """The top of the report: the headline, the findings figure (DIR/figures/findings.png, its
    cells counted by verdict as the headline counts them; one's own experiment left out) and the
    numbers the paper states beside ours, all before the first experiment's section, in report.md
    and report.html."""
    import html
    import json

    from PIL import Image

    from lunar_dqn.apps.experiments.report import COUNTS_KEY, GLANCE_NUMBERS, write_report

    _fake_experiments(tmp_path)
    written = write_report(tmp_path)
    assert written["verdicts"] == {"holds": 2, "does not hold": 1, "cannot tell": 1}
    figure = tmp_path / "figures" / "findings.png"
    assert written["figures"][0] == figure and figure.stat().st_size > 5000
    with Image.open(figure) as image:
        assert json.loads(image.text[COUNTS_KEY]) == written["verdicts"]
    md = written["markdown"].read_text()
    top = md[:md.index("## Netsize")]
    assert written["headline"] in top and top.index(written["headline"]) < top.index("](figures/findings.png)")
    assert "(2 green: holds; 1 red: does not hold; 1 grey: cannot tell)" in top
    beside = top[top.index(GLANCE_NUMBERS):]
    assert "| 256/128: test mean (10 × 100 episodes, ε = 0) | 283.0 (its text: the best of 6 trainings) | " \
           "IQM 275.0 [270.0, 280.0], best 280.0 (3 seeds) | above our best (280.0) by 3.0 |" in beside
    assert "| 256/128: episode when the 100-episode training mean first reached 200 | 830 – 1,012" in beside
    assert "| 110 – 110, median 110 (3 runs) | 0 of 3 of ours inside its range |" in beside
    assert "| 512/256: test mean (10 × 100 episodes, ε = 0) | 284.0" in beside
    assert "| 4 | Gamma | 0.99 solves | cannot tell |" in top and "mine solves" not in top
    page = written["html"].read_text()
    assert page.index(html.escape(written["headline"])) < page.index("data:image/png;base64,") < page.index(
        'id="netsize"')


def test_the_papers_numbers_are_set_beside_ours_with_where_they_lie():
    """A best of the paper's against our range, a range of the paper's counted over our runs;
    runs without the measure (never reached 200, diverged) said, not averaged in."""
    from lunar_dqn.apps.experiments.paper_numbers import PaperNumber, compare, rows

    v = _variant("256/128", [250.0, 270.0, None], solve=[900.0, np.inf, 1100.0])
    best = compare(PaperNumber("netsize", "256/128", "test", 283.0, "text"), v)
    assert best[2] == "283.0 (text)"
    assert best[3] == "250.0 – 270.0, median 260.0 (2 runs, and 1 without one)"
    assert best[4] == "above our best (270.0) by 13.0"
    assert compare(PaperNumber("netsize", "256/128", "test", 260.0, "t"), v)[4] == "inside our range (our best 270.0)"
    assert compare(PaperNumber("netsize", "256/128", "test", 240.0, "t"), v)[4] == "below our worst (250.0) by 10.0"
    ranged = compare(PaperNumber("netsize", "256/128", "solve_episode", (830.0, 1012.0), "logs"), v)
    assert ranged[2] == "830 – 1,012 (logs)" and ranged[4] == "1 of 2 of ours inside its range"
    assert compare(PaperNumber("netsize", "256/128", "test", 283.0, "t"), _variant("256/128", []))[3:] == \
        ["no run has it yet", "cannot compare"]
    table = rows("netsize", [v, _variant("32/16", [100.0])])
    assert table[0] == ["variant", "measure", "the paper", "ours", "here"]
    assert {r[0] for r in table[1:]} == {"256/128"} and len(table) > 2   # the paper gives no number for 32/16
    assert rows("gamma", [v]) == []
