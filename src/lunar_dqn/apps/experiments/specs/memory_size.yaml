# The paper's "future work" on replay memory size (results not shown in the paper), 2 trainings per value.
name: memory_size
title: Replay memory size
description: memory_size in 100 .. 65536
paper: true
preset: paper
seeds: 2
axes:
  memory_size: [100, 1000, 5000, 10000, 30000, 65536]
paper_says: 'The memory size should not be too short (no much difference from not using replay memory), or too high (like sampling the whole history, introducing much noise). (No figure: results not shown.)'
findings:
  - claim: the memory should not be too short (10000 beats 100)
    better: ["10000", "100"]
figures:
  - {kind: box}
  - {kind: mean_curves}
