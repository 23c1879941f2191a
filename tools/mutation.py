"""A mutation score per module (mutmut 3, the ``dev`` extra): every mutant mutmut makes of one
module, run against that module's own test files, so that a module takes minutes, not the suite.

Each run works in ``build/mutation/<module>/``: a copy of ``src/``, ``tests/`` and
``pyproject.toml`` with a ``setup.cfg`` naming the module's file and tests for mutmut, which
writes its mutants under ``mutants/`` there; the working tree is never touched. The score is
killed / (all − equivalent − out of reach): :data:`EQUIVALENT` names, per module, the mutants that
cannot change behaviour and why, :data:`OUT_OF_REACH` those the tool cannot run (a compiled-only
path; docs/tests.md lists both); every other survivor is a gap (write the test that kills it). ``tools/mutants.py`` keeps the named faults that span modules.

    python tools/mutation.py rng stats        # those modules (make mutation MODULE="rng stats")
    python tools/mutation.py --list           # the modules and their test files
    python tools/mutation.py rng --show       # each survivor's diff too
    python tools/mutation.py envs --again     # go on in build/mutation/envs/ (a stopped run, new tests)
    python tools/mutation.py envs --survivors # its survivors again, against this tree's tests
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
WORK = ROOT / "build" / "mutation"

# module -> (its file under src/lunar_dqn, the test files that pin it)
MODULES: dict[str, tuple[str, tuple[str, ...]]] = {
    "rng": ("core/rng.py", ("test_rng.py", "test_streams.py")),
    "stats": ("core/stats.py", ("test_stats.py",)),
    "budget": ("training/budget.py", ("test_budget.py",)),
    "exploration": ("core/exploration.py", ("test_exploration.py",)),
    # the backward's layer-norm and dueling branches against autograd (test_options.py's compiled test cannot
    # trace mutmut's trampolines, so only these two of that file)
    "networks": ("core/networks.py", ("test_networks_memory.py", "test_learner.py",
                                      "test_options.py::test_the_written_out_backward_equals_autograd",
                                      "test_options.py::test_layer_norm_and_dueling_equal_nn_modules")),
    "memory": ("core/memory.py", ("test_networks_memory.py", "test_nstep.py", "test_axes_meet.py",
                             "test_replay_properties.py")),
    "prioritized": ("core/prioritized.py", ("test_prioritized.py", "test_replay_properties.py")),  # noqa: E501
    "learner": ("core/learner.py", ("test_learner.py", "test_learner_parts.py")),
    "envs": ("core/envs.py", ("test_envs.py", "test_env_processes.py", "test_envs_axis.py")),
    "train_state": ("training/train_state.py", ("test_train_state.py", "test_resume_cuts.py")),
    "verdicts": ("apps/experiments/verdicts.py", ("test_experiments.py", "test_verdict_properties.py")),
    "shares": ("jobs/shares.py", ("test_shares.py", "test_parallel.py")),
    "split": ("jobs/split.py", ("test_split.py", "test_resume_cuts.py::test_shares_checkpointed_by_two_versions_still_merge")),
}

# module -> {mutant name: why it cannot change behaviour}; excluded from the score
_CACHE = ("when the block cache refills, or evaluates counters directly: Block's values are bits() of the "
          "counters either way, only its speed changes")
EQUIVALENT: dict[str, dict[str, str]] = {
    "rng": {
        "lunar_dqn.core.rng.x_bits__mutmut_2": "np.errstate(over=None): NumPy never checks integer array overflow, "
                                          "so the wrapping product is the same and nothing warns",
        "lunar_dqn.core.rng.x_to_uniform__mutmut_2": "astype(None) is astype(float64)",
        **{f"lunar_dqn.core.rng.x\u01c1Block\u01c1__call____mutmut_{n}": _CACHE for n in (4, 5, 15, 19, 22, 57, 59)},
        **{f"lunar_dqn.core.rng.x\u01c1Block\u01c1__init____mutmut_{n}": _CACHE for n in (1, 21, 24)},
        **{f"lunar_dqn.core.rng.x\u01c1Block\u01c1__init____mutmut_{n}": "np.asarray/np.full of Python ints is int64 "
           "without the dtype" for n in (4, 6, 17, 20)},
        "lunar_dqn.core.rng.x\u01c1Block\u01c1__call____mutmut_43": "reshape(-2, ...) is reshape(-1, ...) to NumPy",
        "lunar_dqn.core.rng.x\u01c1Block\u01c1_fill__mutmut_30": "reshape(-2, ...) is reshape(-1, ...) to NumPy",
    },
    "stats": {
        **{f"lunar_dqn.core.stats.x_{f}__mutmut_{n}": 'float("NAN") is float("nan")'
           for f, n in (("bootstrap_ci", 14), ("bootstrap_ci", 17), ("iqm", 12))},
        "lunar_dqn.core.stats.x_bootstrap_ci__mutmut_24": "integers(high) is integers(0, high), the same draws",
        **{f"lunar_dqn.core.stats.x_iqm__mutmut_{n}": "a weight is min(i + 1, hi) - max(i, lo) <= 1 already, so "
           "its upper clip never acts" for n in (23, 39)},
        **{f"lunar_dqn.core.stats.x_iqm__mutmut_{n}": "the weights are float64, so their product with the sorted "
           "values of any dtype is float64 without the dtype" for n in (4, 6)},
    },
    "networks": {
        **{f"lunar_dqn.core.networks.x\u01c1Layout\u01c1{f}__mutmut_{n}": "zip's strict only raises where lengths differ, "
           "and these are equal by construction" for f, n in (("__init__", 23), ("__init__", 26), ("__init__", 30),
                                                              ("from_linear", 6), ("from_linear", 10), ("from_linear", 11))},
        "lunar_dqn.core.networks.x\u01c1Layout\u01c1init__mutmut_37": "to(None) keeps a CPU tensor where it is: only "
        "a CUDA device tells (tests/test_devices.py, where a GPU is)",
    },
    "exploration": {
        **{f"lunar_dqn.core.exploration.x\u01c1EpsilonSchedule\u01c1__call____mutmut_{n}": "every caller passes "
           "episodes and steps of as many dimensions (the Explorer's (K, 1) and (K, E), the progress line's (K,) "
           "and (K,)), so either one's ndim gives the shape" for n in (12, 13)},
        "lunar_dqn.core.exploration.x\u01c1EpsilonSchedule\u01c1__call____mutmut_4": "reshape(-2, ...) is reshape(-1, ...) "
                                                                                "to NumPy",
        **{f"lunar_dqn.core.exploration.x\u01c1Explorer\u01c1__init____mutmut_{n}": "np.asarray of int64 seeds (the "
           "population's) or of Python ints is int64 without the dtype" for n in (4, 6)},
    },
    "prioritized": {
        **{f"lunar_dqn.core.prioritized.x\u01c1SumTree\u01c1{f}__mutmut_{n}": "zip's strict only raises where lengths "
           "differ, and these are equal by construction" for f, n in (("set", 9), ("set", 13), ("set", 20),
                                                                      ("find", 48), ("find", 50), ("find", 52))},
        **{f"lunar_dqn.core.prioritized.x\u01c1SumTree\u01c1{f}__mutmut_4": "reshape(-2) is reshape(-1) to NumPy"
           for f in ("set", "find")},
        **{f"lunar_dqn.core.prioritized.x\u01c1SumTree\u01c1__init____mutmut_{n}": "np.zeros is float64 without the "
           "dtype" for n in (16, 18)},
        **{f"lunar_dqn.core.prioritized.x\u01c1SumTree\u01c1set__mutmut_{n}": "values are float64 already (p ** α of "
           "float64 priorities), and a float32's tolist() is the same float" for n in (17, 19)},
        "lunar_dqn.core.prioritized.x\u01c1SumTree\u01c1set__mutmut_5": "which of set's two equal ways (leaf by "
                                                                   "leaf, or by levels) takes SCALAR_SET leaves: speed",
        "lunar_dqn.core.prioritized.x\u01c1SumTree\u01c1find__mutmut_58": "the leaf landed on is 0, so it is never among "
                                                                     "the positive ones: < and <= pick the same",
        **{f"lunar_dqn.core.prioritized.x\u01c1SumTree\u01c1find__mutmut_{n}": "unreachable for sums >= 0: a zero leaf "
           "is landed on only with a positive leaf before it (or none at all)" for n in (64, 66)},
        "lunar_dqn.core.prioritized.x\u01c1PrioritizedMemory\u01c1sample__mutmut_39": "fraction (an agent's progress) is "
                                                                                 "never below 0",
        **{f"lunar_dqn.core.prioritized.x\u01c1PrioritizedMemory\u01c1sample__mutmut_{n}": "no division by zero "
           "happens: a leaf found is positive where its total is, and an empty agent's 0 / 0 is invalid, not a "
           "division by zero" for n in (46, 48)},
        "lunar_dqn.core.prioritized.x\u01c1PrioritizedMemory\u01c1sample__mutmut_55": "an agent's total cancels in "
                                                                                 "w / max w, as N does",
        "lunar_dqn.core.prioritized.x\u01c1PrioritizedMemory\u01c1sample__mutmut_67": "N cancels in w / max w: "
                                                                                 "(N P_i)^-β / max_j (N P_j)^-β",
        "lunar_dqn.core.prioritized.x\u01c1PrioritizedMemory\u01c1sample__mutmut_75": "reshape(-2, 1) is reshape(-1, 1) "
                                                                                 "to NumPy",
        **{f"lunar_dqn.core.prioritized.x\u01c1PrioritizedMemory\u01c1load_state__mutmut_{n}": "np.asarray of a list "
           "of Python floats is float64 without the dtype" for n in (10, 12)},
    },
    "verdicts": {
        "lunar_dqn.apps.experiments.verdicts.x__solve_ci__mutmut_2": "1e+300 is the literal 1e300",
        **{f"lunar_dqn.apps.experiments.verdicts.x__solve_ci__mutmut_{n}": "solves are floats (RunResult's, load_run's "
           "float()), so the array is float64 without the dtype" for n in (5, 7)},
        **{f"lunar_dqn.apps.experiments.verdicts.x\u01c1VariantStats\u01c1__post_init____mutmut_{n}": "test means are "
           "floats (load_run's float()) and an empty list is float64 too" for n in (3, 5)},
        **{f"lunar_dqn.apps.experiments.verdicts.x_num_text__mutmut_{n}": "reached only for ±inf, where x < 0, x <= 0 "
           "and x < 1 agree" for n in (11, 12)},
        **{f"lunar_dqn.apps.experiments.verdicts.x_{f}__mutmut_1": 'a default kind of "XXXX" is, as "", not '
           '"never_solved"' for f in ("_counted", "_too_few")},
        "lunar_dqn.apps.experiments.verdicts.x_load_run__mutmut_32": "rolling_mean's default window is MEAN_WINDOW",
    },
    "memory": {
        "lunar_dqn.core.memory.x_widen_rings__mutmut_20": "padding a ring already as wide by 0 slots changes nothing",
        **{f"lunar_dqn.core.memory.x\u01c1ReplayMemory\u01c1__init____mutmut_{n}": "np.array of Python floats is "
           "float64 without the dtype" for n in (82, 84)},
        **{f"lunar_dqn.core.memory.x\u01c1ReplayMemory\u01c1__init____mutmut_{n}": "np.asarray of Python ints is "
           "int64 without the dtype" for n in (113, 115)},
        **{f"lunar_dqn.core.memory.x\u01c1ReplayMemory\u01c1__init____mutmut_{n}": "how many counters the REPLAY "
           "stream's block holds: " + _CACHE for n in (120, 122, 123, 124)},
        **{f"lunar_dqn.core.memory.x\u01c1ReplayMemory\u01c1_ring__mutmut_{n}": "np.full of a Python int is int64 "
           "without the dtype" for n in (11, 14)},
        "lunar_dqn.core.memory.x\u01c1ReplayMemory\u01c1_locate__mutmut_10": "reshape(-2, ...) is reshape(-1, ...) to "
                                                                        "NumPy",
        "lunar_dqn.core.memory.x_free_step__mutmut_3": "any step below -R is older than every window: -R - 2 frees "
                                                  "as -R - 1 does",
        **{f"lunar_dqn.core.memory.x_widen_rings__mutmut_{n}": "torch.zeros is float32 without the dtype, as final_obs "
           "is" for n in (31, 35)},
        **{f"lunar_dqn.core.memory.x\u01c1ReplayMemory\u01c1_windows__mutmut_{n}": "np.zeros is float64 without the "
           "dtype" for n in (27, 29)},
        **{f"lunar_dqn.core.memory.x\u01c1ReplayMemory\u01c1load_state__mutmut_{n}": "a checkpoint's counters are lists "
           "of Python ints: int64 without the dtype" for n in (16, 18, 23, 25, 30, 32)},
    },
    "learner": {
        **{f"lunar_dqn.core.learner.x{f}__mutmut_{n}": "only a CUDA device tells: on the CPU a tensor made without "
           "its device is where it would be (tests/test_devices.py, where a GPU is)"
           for f, ns in (("\u01c1Learner\u01c1__init__", (4, 13, 16, 24, 26, 41, 43, 47, 49, 53, 55, 60, 63, 171, 173,
                                                          185, 187)),
                         ("\u01c1Learner\u01c1learn", (33, 35)), ("\u01c1Learner\u01c1sync_target", (10, 12)),
                         ("\u01c1Learner\u01c1warm_up", (19, 23))) for n in ns},
        **{f"lunar_dqn.core.learner.x{f}__mutmut_{n}": why for f, n, why in (
            ("\u01c1Learner\u01c1__init__", 18, "the rates, betas and the rest are float64 arrays already (the "
             "builder's np.asarray of Python floats), cast to float32 either way"),
            ("\u01c1Learner\u01c1__init__", 20, "the same: float64 already, cast to float32 either way"),
            ("\u01c1Learner\u01c1__init__", 66, "target periods are int64 already (the builder's)"),
            ("\u01c1Learner\u01c1__init__", 68, "target periods are int64 already (the builder's)"),
            ("\u01c1Learner\u01c1__init__", 95, "base rates are float64 already (the builder's)"),
            ("\u01c1Learner\u01c1__init__", 97, "base rates are float64 already (the builder's)"),
            ("\u01c1Learner\u01c1load_state", 5, "copy_ into the float32 step count converts a list of ints the same"),
            ("\u01c1Learner\u01c1load_state", 7, "copy_ into the float32 step count converts a list of ints the same"),
            ("\u01c1Learner\u01c1load_state", 46, "copy_ into the bool flags converts a list of bools the same"),
            ("\u01c1Learner\u01c1load_state", 48, "copy_ into the bool flags converts a list of bools the same"),
            ("\u01c1Learner\u01c1set_learning_rates", 25, "copy_ into the float32 rates rounds a float64 tensor as "
             "as_tensor(float32) does"),
            ("\u01c1Learner\u01c1set_learning_rates", 27, "copy_ into the float32 rates rounds a float64 tensor as "
             "as_tensor(float32) does"),
            ("\u01c1Learner\u01c1learn", 11, "np.full(shape, None, float32) fills NaN, as np.nan does"),
            ("\u01c1Learner\u01c1learn", 39, "np.full(shape, None, float32) fills NaN, as np.nan does"),
            ("\u01c1Learner\u01c1learn", 18, "every = None filters the steps when all are taken (the same steps) and "
             "fills the errors of all of them: speed only"),
            ("_adam_formula", 26, "adding a bool tensor to the float step count adds 1.0 and 0.0 as its float does"),
            ("_fused_adam", 31, "reading the rates where no agent has a schedule: each is float32(lr), which picks lr"),
            ("__loss_and_slope", 18, "Huber's two pieces agree at |error| = 1 (0.5 each)"),
            ("\u01c1Learner\u01c1due_for_sync", 18, "for integers, floor(s / p) > b / p exactly when floor(s / p) > "
             "floor(b / p)"),
            ("\u01c1Learner\u01c1sync_target", 23, "torch.lerp at weight 1 is its end exactly, so tau = 1 blends to θ "
             "either way"),
            ("\u01c1Learner\u01c1sync_target", 24, "torch.lerp at weight 1 is its end exactly"),
            ("\u01c1Learner\u01c1__init__", 101, "every population is 'scheduled' then: the rates it reads are float32(lr), "
             "which pick lr, and set_learning_rates multiplies by 1: speed only"),
            ("\u01c1Learner\u01c1__init__", 102, "the same as 'XXconstantXX': speed only"))},
        **{f"lunar_dqn.core.learner.x{f}__mutmut_{n}": "zip's strict only raises where lengths differ, and these are "
           "equal by construction (K agents each)" for f, ns in (("\u01c1Learner\u01c1__init__", (78, 83, 86)),
                                                                 ("\u01c1Learner\u01c1set_learning_rates", (12, 15, 16)))
           for n in ns},
        **{f"lunar_dqn.core.learner.x\u01c1Learner\u01c1__init____mutmut_{n}": "a hard copy (tau 1 for all) taken by the "
           "general blend instead: lerp at weight 1 is θ exactly, speed only" for n in (193, 194, 195, 196)},
        **{f"lunar_dqn.core.learner.x{f}__mutmut_{n}": "a bootstrap label that falls through to the mixed branch, "
           "torch.where(no_target, θ, target), which for an all-online or all-target population picks the same "
           "rows: speed only" for f, ns in (("_td_target", (5, 6, 9, 10)),
                                            ("\u01c1Learner\u01c1__init__", (114, 125, 127, 128, 129, 131, 132, 134,
                                                                           135)))
           for n in ns},
        **{f"lunar_dqn.core.learner.x_td_target__mutmut_{n}": "double DQN's Q(s′) of θ computed again where θ is the "
           "bootstrap network already: the same values" for n in (36, 39, 40)},
    },
    "train_state": {
        **{f"lunar_dqn.training.train_state.x\u01c1TrainState\u01c1new__mutmut_{n}": "np.full of a Python int is int64 "
           "without the dtype" for n in (59, 62, 67, 70)},
        **{f"lunar_dqn.training.train_state.x\u01c1TrainState\u01c1from_json__mutmut_{n}": "a checkpoint's lists hold "
           "the field's type already (to_json wrote them from arrays of that dtype; a missing field's value is of it "
           "too), so NumPy infers the same dtype" for n in (21, 23)},
        "lunar_dqn.training.train_state.x__per_agent__mutmut_2": "a field without its default of None: every "
        "TrainState is made by new() or from_json(), which name every field (and it runs at import, out of the "
        "tool's reach, as the others of _per_agent)",
    },
    "split": {
        **{f"lunar_dqn.jobs.split.x_{f}__mutmut_{n}": "zip's strict only raises where lengths differ, and these are "
           "equal by construction (one offset, count and test per share)"
           for f, ns in (("_merge_checkpoints", (38, 41, 42)), ("_merge_events", (7, 10, 11)),
                         ("_merge_videos", (3, 6, 7)), ("merge_runs", (44, 47, 48))) for n in ns},
        **{f"lunar_dqn.jobs.split.x__merge_state__mutmut_{n}": "the max of values that are all equal is that value "
           "(where they differ it is taken either way)" for n in (6, 9)},
    },
    "envs": {
        **{f"lunar_dqn.core.envs.x_unknown_env_message__mutmut_{n}": "get_close_matches' defaults are n=3 and "
           "cutoff=0.6, and only the best match (close[0]) is read, which n does not change" for n in (13, 14, 17)},
        **{f"lunar_dqn.core.envs.x{f}__mutmut_{n}": "zip's strict only raises where lengths differ, and these are "
           "equal by construction (a slot per action, a limit per env, a size per array, an episode per env)"
           for f, ns in (("\u01c1EnvPool\u01c1__init__", (13, 15, 17)), ("\u01c1EnvPool\u01c1step", (21, 24, 25, 42, 46, 47)),
                         ("\u01c1_Shared\u01c1__init__", (48, 51, 52)), ("\u01c1TrainEnvs\u01c1step", (3, 6, 7)),
                         ("\u01c1TrainEnvs\u01c1restore", (25, 28, 33))) for n in ns},
        **{f"lunar_dqn.core.envs.x\u01c1_Shared\u01c1__init____mutmut_{n}": "a larger mapping than needed (8 bytes an "
           "element, or more padding): the same arrays at offsets that still fit" for n in (24, 36, 43)},
        "lunar_dqn.core.envs.x_env_info__mutmut_45": "every gymnasium Space has a shape attribute (None where it has "
        "none), so getattr's default is never used",
        "lunar_dqn.core.envs.x\u01c1_Helper\u01c1__init____mutmut_3": "get_context(None) is the platform's default "
        "start method: fork on Linux before Python 3.14 (the project's is 3.11)",
        **{f"lunar_dqn.core.envs.x\u01c1_Helper\u01c1__init____mutmut_{n}": "the process's name is multiprocessing's "
           "label, which nothing reads" for n in (11, 15, 17, 18)},
        **{f"lunar_dqn.core.envs.x\u01c1_Helper\u01c1_answer__mutmut_{n}": "the helper sends its message UTF-8 encoded, "
           "so decoding never meets an invalid byte and errors= is never used" for n in (11, 12)},
        **{f"lunar_dqn.core.envs.x\u01c1_Helper\u01c1{f}__mutmut_1": "a bool array assigned None is all False"
           for f in ("send_step", "reset")},
        **{f"lunar_dqn.core.envs.x\u01c1_Helper\u01c1reset__mutmut_{n}": "the helper takes every command but q and s "
           "for a reset" for n in (7, 8)},
        **{f"lunar_dqn.core.envs.x\u01c1_Helper\u01c1close__mutmut_{n}": "the helper quits when told (q), so join "
           "returns before any timeout" for n in (5, 6)},
    },
    "shares": {
        "lunar_dqn.jobs.shares.x_train_sharded__mutmut_2": "a sharded population has at least two agents (workers "
        "are never more than the agents), which share env, device and widths (check_population)",
        "lunar_dqn.jobs.shares.x_train_sharded__mutmut_7": "only a CUDA device tells: None resolves as 'cpu' here",
        "lunar_dqn.jobs.shares.x_train_sharded__mutmut_4": "env_kwargs left out of the first probe: each worker's own "
        "probe then refuses them with the same line, and the failed start takes back what it wrote (only slower)",
        "lunar_dqn.jobs.shares.x_resume_sharded__mutmut_4": "fresh=None is falsy, as fresh=False",
        **{f"lunar_dqn.jobs.shares.x_resume_sharded__mutmut_{n}": "zip's strict=False is its default" for n in (40, 43)},
        "lunar_dqn.jobs.shares.x__run__mutmut_13": "a finished share's result is filed under its index; its job field "
        "is never read",
        "lunar_dqn.jobs.shares.x__run__mutmut_18": "a finished share's TrainResult is read for its counts only, not "
        "its configs",
        **{f"lunar_dqn.jobs.shares.x__finished_progress__mutmut_{n}": "Progress.combine counts a testing share's whole "
           "budget and takes the unit from its caller, so a finished share's done_units and unit are never read"
           for n in (5, 7, 12, 14, 23)},
        **{f"lunar_dqn.jobs.shares.x_merge__mutmut_{n}": "RUN/workers/ holds the shares just merged, so it is there to "
           "remove" for n in (25, 27, 29)},
        "lunar_dqn.jobs.shares.x__run__mutmut_62": "a local backend of 3 slots for 2 shares starts the same 2 workers",
        **{f"lunar_dqn.jobs.shares.x__run__mutmut_{n}": "every share's result has notes (_share_result writes them), so "
           "get's default is never used" for n in (90, 92)},
    },
}

# module -> {mutant name: why the tool cannot run it}: not equivalent, but out of its reach (excluded from the
# score, listed in docs/tests.md with the test outside the selection that covers it)
OUT_OF_REACH: dict[str, dict[str, str]] = {
    "learner": {
        "lunar_dqn.core.learner.x_gradient_step__mutmut_66": "changes only the compiled step (fused Adam traced "
        "instead of the formula), and torch.compile cannot trace mutmut's trampolines: tests/test_runtime.py's "
        "compiled runs cover it",
    },
    "train_state": {
        **{f"lunar_dqn.training.train_state.x__per_agent__mutmut_{n}": "runs while the module is imported (the "
           "dataclass's fields), before mutmut maps functions to tests, so it runs none; each breaks every "
           "from_json (1, 3, 4 and 6 seen failing test_train_state.py by hand; 5 and 7 are 4 and 6 spelt "
           "otherwise)" for n in (1, 3, 4, 5, 6, 7)},
    },
}

# a mutant whose tests fail, or hang past mutmut's timeout, or crash their process, did not pass them
CAUGHT = ("killed", "timeout", "segfault")
MUTANT_NAME = re.compile(r"^\s*(\S+__mutmut_\d+): (\w[\w ]*)$")  # statuses such as "no tests"


def _copy_tests(work: Path) -> None:
    """This tree's tests/ into the work folder ``work`` (in place of any copy there)."""
    shutil.rmtree(work / "tests", ignore_errors=True)
    shutil.copytree(ROOT / "tests", work / "tests", ignore=shutil.ignore_patterns("__pycache__"))


def _env(**extra: str) -> dict[str, str]:
    """The environment the mutants' tests run in: the mutated copy, not this tree (no PYTHONPATH of ours), one
    thread, no display, Hypothesis' CI profile; ``extra`` on top."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env.update(OMP_NUM_THREADS="1", MPLBACKEND="Agg", HYPOTHESIS_PROFILE="ci", **extra)
    return env


def _prepare(module: str) -> Path:
    source, tests = MODULES[module]
    work = WORK / module
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    shutil.copytree(ROOT / "src", work / "src", ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
    _copy_tests(work)
    shutil.copy(ROOT / "pyproject.toml", work / "pyproject.toml")
    selection = "\n    ".join(f"tests/{t}" for t in tests)
    (work / "setup.cfg").write_text(
        "[mutmut]\nsource_paths = src\n"
        f"only_mutate = src/lunar_dqn/{source}\n"
        f"pytest_add_cli_args_test_selection =\n    {selection}\n"
        "pytest_add_cli_args = -p no:randomly -x -q -p no:cacheprovider\n"
        # a mutant that spins is stopped after 8x its tests' CPU time (mutmut's default, 30x, let one loop
        # of core.envs run for minutes); a blocked one is stopped by the tests' own waits
        "timeout_multiplier = 4\n")
    return work


def _results(work: Path, env: dict[str, str]) -> dict[str, str]:
    done = subprocess.run([sys.executable, "-m", "mutmut", "results", "--all", "true"], cwd=work, env=env,
                          capture_output=True, text=True)
    out: dict[str, str] = {}
    for line in done.stdout.splitlines():
        match = MUTANT_NAME.match(line)
        if match:
            out[match.group(1)] = match.group(2)
    return out


def run(module: str, show: bool, again: bool = False) -> dict[str, object]:
    work = WORK / module if again and (WORK / module / "mutants").is_dir() else _prepare(module)
    if again:  # this tree's tests into the kept copy (mutmut checks again what a change of them may alter)
        _copy_tests(work)
    env = _env()
    began = time.monotonic()
    subprocess.run([sys.executable, "-m", "mutmut", "run", "--max-children", "1"], cwd=work, env=env,
                   stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    results = _results(work, env)
    equivalent = EQUIVALENT.get(module, {})
    out_of_reach = OUT_OF_REACH.get(module, {})
    counted = {name: status for name, status in results.items() if name not in equivalent and name not in out_of_reach}
    stale = sorted(n for n in (*equivalent, *out_of_reach) if n not in results)
    if stale:  # an edit renumbered the function's mutants: name them again
        print(f"{module}: {len(stale)} excluded names match no mutant: {', '.join(stale)}")
    killed = [n for n, s in counted.items() if s in CAUGHT]
    survived = sorted(n for n, s in counted.items() if s not in CAUGHT)
    score = len(killed) / len(counted) if counted else float("nan")
    summary = {"module": module, "mutants": len(results), "equivalent": len(equivalent),
               "out_of_reach": len(out_of_reach), "killed": len(killed),
               "score": round(100 * score, 1), "survivors": {n: counted[n] for n in survived},
               "minutes": round((time.monotonic() - began) / 60, 1)}
    print(f"{module}: {len(killed)} of {len(counted)} killed ({summary['score']}%), "
          f"{len(equivalent)} equivalent and {len(out_of_reach)} out of the tool's reach excluded, "
          f"{summary['minutes']} min")
    for name in survived:
        print(f"  {counted[name]:<10} {name}")
        if show:
            diff = subprocess.run([sys.executable, "-m", "mutmut", "show", name], cwd=work, env=env,
                                  capture_output=True, text=True).stdout
            print("    " + diff.strip().replace("\n", "\n    "))
    (WORK / f"{module}.json").write_text(json.dumps(summary, indent=1))
    return summary


def rerun_survivors(module: str) -> dict[str, str]:
    """Each survivor (not named equivalent or out of reach) of the module's kept work folder run again against this
    tree's tests, switched on as mutmut does (``MUTANT_UNDER_TEST``) in its mutants folder: {name: killed or
    survived}. For tests written after a run, where ``mutmut run NAMES`` checks every mutant again."""
    work = WORK / module / "mutants"
    summary = json.loads((WORK / f"{module}.json").read_text())
    names = [n for n, status in summary["survivors"].items() if status in ("survived", "no tests")  # not unchecked
             and n not in EQUIVALENT.get(module, {}) and n not in OUT_OF_REACH.get(module, {})]
    _copy_tests(work)
    env = _env(PYTHONPATH="src")
    tests = [f"tests/{t}" for t in MODULES[module][1]]
    verdicts = {}
    for name in names:
        try:
            done = subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:randomly", "-p",
                                   "no:cacheprovider", *tests], cwd=work, env={**env, "MUTANT_UNDER_TEST": name},
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=600)
            verdicts[name] = "survived" if done.returncode == 0 else "killed"
        except subprocess.TimeoutExpired:
            verdicts[name] = "killed"  # past 10 minutes: it hangs, as a timeout counts
        print(f"  {verdicts[name]:<10} {name}")
    print(f"{module}: {sum(v == 'killed' for v in verdicts.values())} of {len(names)} survivors killed now")
    return verdicts


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("modules", nargs="*", help=f"of: {', '.join(MODULES)}")
    parser.add_argument("--list", action="store_true", help="list the modules and their tests")
    parser.add_argument("--show", action="store_true", help="print each survivor's diff")
    parser.add_argument("--survivors", action="store_true",
                        help="run the kept work folder's survivors again against this tree's tests")
    parser.add_argument("--again", action="store_true",
                        help="go on in the module's kept work folder (a stopped run), with this tree's tests; "
                             "mutmut decides which of its results still hold")
    args = parser.parse_args(argv)
    if args.list or not args.modules:
        for name, (source, tests) in MODULES.items():
            print(f"{name:<12} src/lunar_dqn/{source:<24} {' '.join(tests)}")
        return 0
    unknown = [m for m in args.modules if m not in MODULES]
    if unknown:
        parser.error(f"unknown modules {unknown}; known: {', '.join(MODULES)}")
    if args.survivors:
        return 1 if any(v == "survived" for m in args.modules for v in rerun_survivors(m).values()) else 0
    survivors = 0
    for module in args.modules:
        survivors += len(run(module, args.show, args.again)["survivors"])
    return 1 if survivors else 0


if __name__ == "__main__":
    sys.exit(main())
