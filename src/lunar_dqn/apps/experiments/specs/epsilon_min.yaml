# Experiment 3 of the paper (Fig 7): the exploration floor, 2 trainings per value.
name: epsilon_min
title: Exploration floor ε_min (paper Fig 7)
description: epsilon_min in 0 .. 0.2
paper: true
preset: paper
seeds: 2
axes:
  epsilon_min: [0.0, 0.01, 0.03, 0.05, 0.1, 0.2]
paper_says: Intuitively, ε_min should not be large [...] Results in Fig 7 confirms this heuristic, with ε_min = 0 clearly has the best performance.
findings:
  - claim: ε_min = 0 clearly has the best performance
    best: ["0"]
figures:
  - {kind: box, paper_figure: Fig 7}
  - {kind: mean_curves}
