# Experiment 3 of the paper (Fig 6): the per-episode exploration decay, 2 trainings per value.
name: epsilon_decay
title: Exploration decay ε_decay (paper Fig 6)
description: epsilon_decay in 0.9 .. 0.998
paper: true
preset: paper
seeds: 2
axes:
  epsilon_decay: [0.9, 0.95, 0.97, 0.99, 0.994, 0.998]
paper_says: ε_decay = 0.9 will effectively disable the exploration after 100 episodes, and the learning is slower and less stable. [...] ε_decay = 0.99 could be a better choice than the initial guess of 0.998, faster training with less test outliers.
findings:
  - claim: ε_decay = 0.9 (exploration gone after about 100 episodes) learns slower than 0.998
    faster: ["0.998", "0.9"]
  - claim: ε_decay = 0.99 trains faster than the initial guess 0.998
    faster: ["0.99", "0.998"]
figures:
  - {kind: box, paper_figure: Fig 6}
  - {kind: mean_curves}
