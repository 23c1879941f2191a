# Experiment 4 of the paper (Fig 8): the learning rate, 2 trainings per value.
name: learning_rate
title: Learning rate α (paper Fig 8)
description: learning_rate in 1e-2 .. 1e-5
paper: true
preset: paper
seeds: 2
axes:
  learning_rate: [1.0e-2, 1.0e-3, 5.0e-4, 1.0e-4, 5.0e-5, 1.0e-5]
paper_says: Our models is sensitive to the learning rate, with a small working range [5 × 10⁻⁴, 5 × 10⁻⁵].
findings:
  - claim: the working range is [5e-5, 5e-4]
    solved: [5e-4, 1e-4, 5e-5]
  - claim: α = 1e-2 and 1e-3 do not work (diverge)
    never_solved: ["0.01", 1e-3]
  - claim: α = 1e-5 lies outside the working range
    never_solved: [1e-5]
figures:
  - {kind: box, paper_figure: Fig 8}
  - {kind: mean_curves}
