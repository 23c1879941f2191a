# Experiment 2 of the paper (Fig 4): the discount factor, 2 trainings per value.
name: gamma
title: Discount factor γ (paper Fig 4)
description: gamma in 0.87 .. 0.999
paper: true
preset: paper
seeds: 2
axes:
  gamma: [0.87, 0.93, 0.96, 0.99, 0.995, 0.999]
paper_says: We see γ = 0.99, 0.995 have good performance, but γ ≤ 0.96 is not working. However, an extreme value like γ = 0.999 also does not work, meaning it is still necessary for the model to consider immediate reward. (2 trainings per value; the better of the two plotted.)
findings:
  - claim: γ = 0.99 and 0.995 perform well (solved)
    solved: ["0.99", "0.995"]
  - claim: γ ≤ 0.96 never solves
    never_solved: ["0.87", "0.93", "0.96"]
  - claim: γ = 0.999 does not work either
    never_solved: ["0.999"]
figures:
  - {kind: box, paper_figure: Fig 4}
  - {kind: mean_curves}
