# Experiment 1 of the paper (Figs 1 and 2): 256/128 with and without experience replay, 6 trainings each.
name: replay
title: Experience replay (paper Figs 1 and 2)
description: 256/128 with replay (65536, batch 32) and without (the last 32 transitions)
paper: true
preset: paper
seeds: 6
variants:
  - {label: replay, set: {}}
  # "no replay" in the paper's code: a memory of the last 32 transitions, trained on all of them every step
  - {label: no replay, set: {memory_size: 32, batch_size: 32, learning_starts: 32}}
paper_says: 'We disable the experience replay of the best-performing 256/128 model and did another 6 times of train/test for comparison. [...] Instability is obvious in both training and test. Performance is also much worse than Fig 1. (Fig 1: the 256/128 with replay, test 283.)'
findings:
  - claim: with experience replay the agent solves the task (test mean >= 200)
    solved: [replay]
  - claim: experience replay beats training on the last 32 transitions
    better: [replay, no replay]
figures:
  - {kind: run_curve, variant: replay, paper_figure: Fig 1}
  - {kind: run_curve, variant: no replay, paper_figure: Fig 2}
  - {kind: box}
  - {kind: mean_curves}
