experiments:
  gamma:
    title: Discount factor γ (paper Fig 4)
    seeds: 2
    set: {}
    spec:
      name: gamma
      title: Discount factor γ (paper Fig 4)
      description: gamma in 0.87 .. 0.999
      paper: true
      preset: paper
      seeds: 2
      axes:
        gamma:
        - 0.87
        - 0.93
        - 0.96
        - 0.99
        - 0.995
        - 0.999
      paper_says: We see γ = 0.99, 0.995 have good performance, but γ ≤ 0.96 is not
        working. However, an extreme value like γ = 0.999 also does not work, meaning
        it is still necessary for the model to consider immediate reward. (2 trainings
        per value; the better of the two plotted.)
      findings:
      - claim: γ = 0.99 and 0.995 perform well (solved)
        solved:
        - '0.99'
        - '0.995'
      - claim: γ ≤ 0.96 never solves
        never_solved:
        - '0.87'
        - '0.93'
        - '0.96'
      - claim: γ = 0.999 does not work either
        never_solved:
        - '0.999'
      figures:
      - kind: box
        paper_figure: Fig 4
      - kind: mean_curves
    runs:
    - id: 0bc27b72dc06
      variant: '0.87'
      seed: 0
    - id: 3c7ed2dbf1b2
      variant: '0.87'
      seed: 1
    - id: 776244ace159
      variant: '0.93'
      seed: 0
    - id: 097aeedabc5e
      variant: '0.93'
      seed: 1
    - id: d467ecb15294
      variant: '0.96'
      seed: 0
    - id: 04fee4aebef0
      variant: '0.96'
      seed: 1
    - id: 4cfe7cf3b429
      variant: '0.99'
      seed: 0
    - id: 127206ebe316
      variant: '0.99'
      seed: 1
    - id: f6d0839d4a5c
      variant: '0.995'
      seed: 0
    - id: cd81cf8914b3
      variant: '0.995'
      seed: 1
    - id: 2dcd1d2e1cec
      variant: '0.999'
      seed: 0
    - id: 4b04c7dfecd7
      variant: '0.999'
      seed: 1
  epsilon_start:
    title: Initial exploration ε_start (paper Fig 5)
    seeds: 2
    set: {}
    spec:
      name: epsilon_start
      title: Initial exploration ε_start (paper Fig 5)
      description: epsilon_start in 0.01 .. 1.0
      paper: true
      preset: paper
      seeds: 2
      axes:
        epsilon_start:
        - 0.01
        - 0.2
        - 0.5
        - 0.7
        - 0.9
        - 1.0
      paper_says: Even ε_start = 0.01 leads to a good performance after 2000 episodes;
        however, the learning is slower and less stable. ε_start = 0.5 seems to be
        a good option, fastest learning with less outliers [...] even though ε_start
        = 1.0 has best mean reward.
      findings:
      - claim: even ε_start = 0.01 reaches a good performance after 2000 episodes
        solved:
        - '0.01'
      - claim: ε_start = 1.0 has the best mean reward
        best:
        - '1'
      - claim: ε_start = 0.5 learns faster than ε_start = 0.01
        faster:
        - '0.5'
        - '0.01'
      figures:
      - kind: box
        paper_figure: Fig 5
      - kind: mean_curves
    runs:
    - id: 6fa74ca704e6
      variant: '0.01'
      seed: 0
    - id: ccc98c150794
      variant: '0.01'
      seed: 1
    - id: 73fbda4e96f5
      variant: '0.2'
      seed: 0
    - id: 38749d2dbdd2
      variant: '0.2'
      seed: 1
    - id: 46954f8773ca
      variant: '0.5'
      seed: 0
    - id: efc2c024b4e0
      variant: '0.5'
      seed: 1
    - id: ee157bc5961f
      variant: '0.7'
      seed: 0
    - id: 91fbfa272f45
      variant: '0.7'
      seed: 1
    - id: c4b0dbf1ed5e
      variant: '0.9'
      seed: 0
    - id: d33264057cb7
      variant: '0.9'
      seed: 1
    - id: 4cfe7cf3b429
      variant: '1'
      seed: 0
    - id: 127206ebe316
      variant: '1'
      seed: 1
  epsilon_min:
    title: Exploration floor ε_min (paper Fig 7)
    seeds: 2
    set: {}
    spec:
      name: epsilon_min
      title: Exploration floor ε_min (paper Fig 7)
      description: epsilon_min in 0 .. 0.2
      paper: true
      preset: paper
      seeds: 2
      axes:
        epsilon_min:
        - 0.0
        - 0.01
        - 0.03
        - 0.05
        - 0.1
        - 0.2
      paper_says: Intuitively, ε_min should not be large [...] Results in Fig 7 confirms
        this heuristic, with ε_min = 0 clearly has the best performance.
      findings:
      - claim: ε_min = 0 clearly has the best performance
        best:
        - '0'
      figures:
      - kind: box
        paper_figure: Fig 7
      - kind: mean_curves
    runs:
    - id: 4cfe7cf3b429
      variant: '0'
      seed: 0
    - id: 127206ebe316
      variant: '0'
      seed: 1
    - id: 19ff350b4aa1
      variant: '0.01'
      seed: 0
    - id: 83faf52b1b3e
      variant: '0.01'
      seed: 1
    - id: 055235c0f731
      variant: '0.03'
      seed: 0
    - id: 62456c733d3a
      variant: '0.03'
      seed: 1
    - id: 3ebb6fbc9b19
      variant: '0.05'
      seed: 0
    - id: eb64a6806940
      variant: '0.05'
      seed: 1
    - id: 81897ccb0026
      variant: '0.1'
      seed: 0
    - id: 3dc2a0b48365
      variant: '0.1'
      seed: 1
    - id: 7b968efadbf0
      variant: '0.2'
      seed: 0
    - id: 2698bcd8d1a3
      variant: '0.2'
      seed: 1
