# The paper's "future work" on replay sample size (results not shown in the paper), 2 trainings per value.
name: sample_size
title: Replay sample size (batch size)
description: batch_size 32 and 64
paper: true
preset: paper
seeds: 2
axes:
  batch_size: [32, 64]
findings:
  - claim: the sample size has no strong effect (32 and 64 alike)
    similar: ["32", "64"]
figures:
  - {kind: box}
  - {kind: mean_curves}
