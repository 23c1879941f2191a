# The paper's "future work" on replay sample size (results not shown in the paper), 2 trainings per value.
name: sample_size
title: Replay sample size (batch size)
description: batch_size 32 and 64
paper: true
preset: paper
seeds: 2
axes:
  batch_size: [32, 64]
paper_says: 'Sample size does not have strong effect as long as it is not too small, because more samples is just like more training. (No figure: results not shown.)'
findings:
  - claim: the sample size has no strong effect (32 and 64 alike)
    similar: ["32", "64"]
figures:
  - {kind: box}
  - {kind: mean_curves}
