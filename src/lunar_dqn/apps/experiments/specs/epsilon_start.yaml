# Experiment 3 of the paper (Fig 5): the initial exploration rate, 2 trainings per value.
name: epsilon_start
title: Initial exploration ε_start (paper Fig 5)
description: epsilon_start in 0.01 .. 1.0
paper: true
preset: paper
seeds: 2
axes:
  epsilon_start: [0.01, 0.2, 0.5, 0.7, 0.9, 1.0]
paper_says: Even ε_start = 0.01 leads to a good performance after 2000 episodes; however, the learning is slower and less stable. ε_start = 0.5 seems to be a good option, fastest learning with less outliers [...] even though ε_start = 1.0 has best mean reward.
findings:
  - claim: even ε_start = 0.01 reaches a good performance after 2000 episodes
    solved: ["0.01"]
  - claim: ε_start = 1.0 has the best mean reward
    best: ["1"]
  - claim: ε_start = 0.5 learns faster than ε_start = 0.01
    faster: ["0.5", "0.01"]
figures:
  - {kind: box, paper_figure: Fig 5}
  - {kind: mean_curves}
