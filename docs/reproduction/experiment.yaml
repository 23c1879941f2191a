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
