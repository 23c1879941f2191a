experiments:
  gamma:
    title: Discount factor γ (paper Fig 4)
    seeds: 3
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
    - id: 5db83a3e3a29
      variant: '0.87'
      seed: 2
    - id: 776244ace159
      variant: '0.93'
      seed: 0
    - id: 097aeedabc5e
      variant: '0.93'
      seed: 1
    - id: b0d4b3428891
      variant: '0.93'
      seed: 2
    - id: d467ecb15294
      variant: '0.96'
      seed: 0
    - id: 04fee4aebef0
      variant: '0.96'
      seed: 1
    - id: c3bba4b3bfd9
      variant: '0.96'
      seed: 2
    - id: 4cfe7cf3b429
      variant: '0.99'
      seed: 0
    - id: 127206ebe316
      variant: '0.99'
      seed: 1
    - id: 58b5aede869d
      variant: '0.99'
      seed: 2
    - id: f6d0839d4a5c
      variant: '0.995'
      seed: 0
    - id: cd81cf8914b3
      variant: '0.995'
      seed: 1
    - id: eea72bb0f74c
      variant: '0.995'
      seed: 2
    - id: 2dcd1d2e1cec
      variant: '0.999'
      seed: 0
    - id: 4b04c7dfecd7
      variant: '0.999'
      seed: 1
    - id: f1ed9e92fc9d
      variant: '0.999'
      seed: 2
  epsilon_start:
    title: Initial exploration ε_start (paper Fig 5)
    seeds: 3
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
    - id: fdec368805ba
      variant: '0.01'
      seed: 2
    - id: 73fbda4e96f5
      variant: '0.2'
      seed: 0
    - id: 38749d2dbdd2
      variant: '0.2'
      seed: 1
    - id: 0e856d81681e
      variant: '0.2'
      seed: 2
    - id: 46954f8773ca
      variant: '0.5'
      seed: 0
    - id: efc2c024b4e0
      variant: '0.5'
      seed: 1
    - id: a83460258c42
      variant: '0.5'
      seed: 2
    - id: ee157bc5961f
      variant: '0.7'
      seed: 0
    - id: 91fbfa272f45
      variant: '0.7'
      seed: 1
    - id: 4045c80be865
      variant: '0.7'
      seed: 2
    - id: c4b0dbf1ed5e
      variant: '0.9'
      seed: 0
    - id: d33264057cb7
      variant: '0.9'
      seed: 1
    - id: 16d1d69ae7c2
      variant: '0.9'
      seed: 2
    - id: 4cfe7cf3b429
      variant: '1'
      seed: 0
    - id: 127206ebe316
      variant: '1'
      seed: 1
    - id: 58b5aede869d
      variant: '1'
      seed: 2
  epsilon_min:
    title: Exploration floor ε_min (paper Fig 7)
    seeds: 3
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
    - id: 58b5aede869d
      variant: '0'
      seed: 2
    - id: 19ff350b4aa1
      variant: '0.01'
      seed: 0
    - id: 83faf52b1b3e
      variant: '0.01'
      seed: 1
    - id: c0f99e912597
      variant: '0.01'
      seed: 2
    - id: 055235c0f731
      variant: '0.03'
      seed: 0
    - id: 62456c733d3a
      variant: '0.03'
      seed: 1
    - id: 1b394c74a34e
      variant: '0.03'
      seed: 2
    - id: 3ebb6fbc9b19
      variant: '0.05'
      seed: 0
    - id: eb64a6806940
      variant: '0.05'
      seed: 1
    - id: 1f4c54b9bb48
      variant: '0.05'
      seed: 2
    - id: 81897ccb0026
      variant: '0.1'
      seed: 0
    - id: 3dc2a0b48365
      variant: '0.1'
      seed: 1
    - id: f621058f26bf
      variant: '0.1'
      seed: 2
    - id: 7b968efadbf0
      variant: '0.2'
      seed: 0
    - id: 2698bcd8d1a3
      variant: '0.2'
      seed: 1
    - id: 768dcb105529
      variant: '0.2'
      seed: 2
  epsilon_decay:
    title: Exploration decay ε_decay (paper Fig 6)
    seeds: 3
    set: {}
    spec:
      name: epsilon_decay
      title: Exploration decay ε_decay (paper Fig 6)
      description: epsilon_decay in 0.9 .. 0.998
      paper: true
      preset: paper
      seeds: 2
      axes:
        epsilon_decay:
        - 0.9
        - 0.95
        - 0.97
        - 0.99
        - 0.994
        - 0.998
      paper_says: ε_decay = 0.9 will effectively disable the exploration after 100
        episodes, and the learning is slower and less stable. [...] ε_decay = 0.99
        could be a better choice than the initial guess of 0.998, faster training
        with less test outliers.
      findings:
      - claim: ε_decay = 0.9 (exploration gone after about 100 episodes) learns slower
          than 0.998
        faster:
        - '0.998'
        - '0.9'
      - claim: ε_decay = 0.99 trains faster than the initial guess 0.998
        faster:
        - '0.99'
        - '0.998'
      figures:
      - kind: box
        paper_figure: Fig 6
      - kind: mean_curves
    runs:
    - id: e2e16b3cc4a0
      variant: '0.9'
      seed: 0
    - id: 7872d0f82b48
      variant: '0.9'
      seed: 1
    - id: d7e5d6e880f5
      variant: '0.9'
      seed: 2
    - id: ecc0dafc3ca6
      variant: '0.95'
      seed: 0
    - id: ab760fed9151
      variant: '0.95'
      seed: 1
    - id: df4ea7235cf3
      variant: '0.95'
      seed: 2
    - id: 21cc6ec15794
      variant: '0.97'
      seed: 0
    - id: fee757aa7cd4
      variant: '0.97'
      seed: 1
    - id: e3d74ca3f4ca
      variant: '0.97'
      seed: 2
    - id: f851f821a05d
      variant: '0.99'
      seed: 0
    - id: efa7ce00838a
      variant: '0.99'
      seed: 1
    - id: 8299ae131029
      variant: '0.99'
      seed: 2
    - id: 9061d9e6cc23
      variant: '0.994'
      seed: 0
    - id: 22413b680a14
      variant: '0.994'
      seed: 1
    - id: d9caa4c85354
      variant: '0.994'
      seed: 2
    - id: 4cfe7cf3b429
      variant: '0.998'
      seed: 0
    - id: 127206ebe316
      variant: '0.998'
      seed: 1
    - id: 58b5aede869d
      variant: '0.998'
      seed: 2
  learning_rate:
    title: Learning rate α (paper Fig 8)
    seeds: 3
    variant_seeds:
      5e-4: 5
    set: {}
    spec:
      name: learning_rate
      title: Learning rate α (paper Fig 8)
      description: learning_rate in 1e-2 .. 1e-5
      paper: true
      preset: paper
      seeds: 2
      axes:
        learning_rate:
        - 0.01
        - 0.001
        - 0.0005
        - 0.0001
        - 5.0e-05
        - 1.0e-05
      paper_says: Our models is sensitive to the learning rate, with a small working
        range [5 × 10⁻⁴, 5 × 10⁻⁵].
      findings:
      - claim: the working range is [5e-5, 5e-4]
        solved:
        - 5e-4
        - 1e-4
        - 5e-5
      - claim: α = 1e-2 and 1e-3 do not work (diverge)
        never_solved:
        - '0.01'
        - 1e-3
      - claim: α = 1e-5 lies outside the working range
        never_solved:
        - 1e-5
      figures:
      - kind: box
        paper_figure: Fig 8
      - kind: mean_curves
    runs:
    - id: 76ac3805a365
      variant: '0.01'
      seed: 0
    - id: 8058734f8153
      variant: '0.01'
      seed: 1
    - id: 7d031b791d7f
      variant: '0.01'
      seed: 2
    - id: bea040650614
      variant: 1e-3
      seed: 0
    - id: 6eeec895ed24
      variant: 1e-3
      seed: 1
    - id: 440faeb461f0
      variant: 1e-3
      seed: 2
    - id: 05cce1f8f8ee
      variant: 5e-4
      seed: 0
    - id: 17385e07d2a9
      variant: 5e-4
      seed: 1
    - id: a8ea984416dc
      variant: 5e-4
      seed: 2
    - id: 9144d837d610
      variant: 5e-4
      seed: 3
    - id: 1a719cfaab8c
      variant: 5e-4
      seed: 4
    - id: 4cfe7cf3b429
      variant: 1e-4
      seed: 0
    - id: 127206ebe316
      variant: 1e-4
      seed: 1
    - id: 58b5aede869d
      variant: 1e-4
      seed: 2
    - id: f9e33f9bc51e
      variant: 5e-5
      seed: 0
    - id: 73cc2572a94b
      variant: 5e-5
      seed: 1
    - id: 1a6bc7b38f8c
      variant: 5e-5
      seed: 2
    - id: 505368a4b173
      variant: 1e-5
      seed: 0
    - id: c111a7281094
      variant: 1e-5
      seed: 1
    - id: d8f137e07d92
      variant: 1e-5
      seed: 2
  memory_size:
    title: Replay memory size
    seeds: 2
    variant_seeds:
      '100': 5
      '10000': 5
    set: {}
    spec:
      name: memory_size
      title: Replay memory size
      description: memory_size in 100 .. 65536
      paper: true
      preset: paper
      seeds: 2
      axes:
        memory_size:
        - 100
        - 1000
        - 5000
        - 10000
        - 30000
        - 65536
      paper_says: 'The memory size should not be too short (no much difference from
        not using replay memory), or too high (like sampling the whole history, introducing
        much noise). (No figure: results not shown.)'
      findings:
      - claim: the memory should not be too short (10000 beats 100)
        better:
        - '10000'
        - '100'
      figures:
      - kind: box
      - kind: mean_curves
    runs:
    - id: 9e57def98c79
      variant: '100'
      seed: 0
    - id: 6136158e756f
      variant: '100'
      seed: 1
    - id: b54f7466bac4
      variant: '100'
      seed: 2
    - id: 07a5fd09fb7a
      variant: '100'
      seed: 3
    - id: 8fcf009c07a5
      variant: '100'
      seed: 4
    - id: b4ff972c2347
      variant: '1000'
      seed: 0
    - id: 89325dd48e10
      variant: '1000'
      seed: 1
    - id: 3692d147e477
      variant: '5000'
      seed: 0
    - id: 618f0f2bbe70
      variant: '5000'
      seed: 1
    - id: d6cb3e5db226
      variant: '10000'
      seed: 0
    - id: 478abdd99152
      variant: '10000'
      seed: 1
    - id: a0a56ad33194
      variant: '10000'
      seed: 2
    - id: 3ff432b060c9
      variant: '10000'
      seed: 3
    - id: aeb6aa1244cf
      variant: '10000'
      seed: 4
    - id: a69f82f5fbb7
      variant: '30000'
      seed: 0
    - id: f632332ca113
      variant: '30000'
      seed: 1
    - id: 4cfe7cf3b429
      variant: '65536'
      seed: 0
    - id: 127206ebe316
      variant: '65536'
      seed: 1
  sample_size:
    title: Replay sample size (batch size)
    seeds: 3
    set: {}
    spec:
      name: sample_size
      title: Replay sample size (batch size)
      description: batch_size 32 and 64
      paper: true
      preset: paper
      seeds: 2
      axes:
        batch_size:
        - 32
        - 64
      paper_says: 'Sample size does not have strong effect as long as it is not too
        small, because more samples is just like more training. (No figure: results
        not shown.)'
      findings:
      - claim: the sample size has no strong effect (32 and 64 alike)
        similar:
        - '32'
        - '64'
      figures:
      - kind: box
      - kind: mean_curves
    runs:
    - id: 4cfe7cf3b429
      variant: '32'
      seed: 0
    - id: 127206ebe316
      variant: '32'
      seed: 1
    - id: 58b5aede869d
      variant: '32'
      seed: 2
    - id: 275c9e0ba9b0
      variant: '64'
      seed: 0
    - id: 538a95543cc7
      variant: '64'
      seed: 1
    - id: 2c6f7dc61209
      variant: '64'
      seed: 2
  netsize:
    title: Network size (paper Fig 3)
    seeds: 6
    set: {}
    spec:
      name: netsize
      title: Network size (paper Fig 3)
      description: ten hidden-layer shapes, the paper's defaults otherwise
      paper: true
      preset: paper
      seeds: 6
      variants:
      - label: 32/16
        set:
          hidden_sizes:
          - 32
          - 16
      - label: 64/32
        set:
          hidden_sizes:
          - 64
          - 32
      - label: 96/48
        set:
          hidden_sizes:
          - 96
          - 48
      - label: 128/64
        set:
          hidden_sizes:
          - 128
          - 64
      - label: 128/64/32
        set:
          hidden_sizes:
          - 128
          - 64
          - 32
      - label: 192/96
        set:
          hidden_sizes:
          - 192
          - 96
      - label: 256/128
        set:
          hidden_sizes:
          - 256
          - 128
      - label: 256/128/64
        set:
          hidden_sizes:
          - 256
          - 128
          - 64
      - label: 512/256
        set:
          hidden_sizes:
          - 512
          - 256
          episodes: 2500
      - label: 512/256/128
        set:
          hidden_sizes:
          - 512
          - 256
          - 128
          episodes: 2500
      paper_says: Our best models include a 256/128 model achieving mean test reward
        of 283 [...] A 512-256 network also achieves a mean test reward of 284. [...]
        The advantage of larger hidden layers is clear, but it is a surprise that
        a deeper 3-layer network performs worse and more unstable [...] than their
        corresponding 2-layer networks. (6 trainings per size; 512/256 and 512/256/128
        trained 2,500 episodes.)
      findings:
      - claim: larger hidden layers do better (256/128 beats 32/16)
        better:
        - 256/128
        - 32/16
      - claim: a 3-layer network does worse than its 2-layer counterpart
        better:
        - - 128/64
          - 128/64/32
        - - 256/128
          - 256/128/64
        - - 512/256
          - 512/256/128
      - claim: 512/256 performs at the level of 256/128
        similar:
        - 512/256
        - 256/128
      - claim: the best network is 256/128 or 512/256
        best:
        - 256/128
        - 512/256
      figures:
      - kind: box
        paper_figure: Fig 3
        extra:
        - experiment: replay
          variant: no replay
      - kind: mean_curves
    runs:
    - id: 3d0b4ae59d83
      variant: 32/16
      seed: 0
    - id: b51e1262f6ee
      variant: 32/16
      seed: 1
    - id: 614fefbc68bc
      variant: 32/16
      seed: 2
    - id: ad4b7c2806b6
      variant: 32/16
      seed: 3
    - id: 76040e917bca
      variant: 32/16
      seed: 4
    - id: f9758c9bd845
      variant: 32/16
      seed: 5
    - id: f2e9aded8414
      variant: 64/32
      seed: 0
    - id: f46cbc8c6ca9
      variant: 64/32
      seed: 1
    - id: 7b906fb53c99
      variant: 64/32
      seed: 2
    - id: 37d83c61af36
      variant: 64/32
      seed: 3
    - id: e6fb6aa8adcf
      variant: 64/32
      seed: 4
    - id: 40437a9d0f0a
      variant: 64/32
      seed: 5
    - id: 4d7397201cd0
      variant: 96/48
      seed: 0
    - id: 6a82eb34a47d
      variant: 96/48
      seed: 1
    - id: c3a95cb9aa54
      variant: 96/48
      seed: 2
    - id: 96b30a78e28c
      variant: 96/48
      seed: 3
    - id: 538443e21ed1
      variant: 96/48
      seed: 4
    - id: 2c2eddbdaf23
      variant: 96/48
      seed: 5
    - id: 0f8144b2134d
      variant: 128/64
      seed: 0
    - id: 8ca1d0022d1c
      variant: 128/64
      seed: 1
    - id: 59ee6c8b32f4
      variant: 128/64
      seed: 2
    - id: 8e1fe08e1c02
      variant: 128/64
      seed: 3
    - id: f16e86372740
      variant: 128/64
      seed: 4
    - id: c75c9760306a
      variant: 128/64
      seed: 5
    - id: 927cd20aba37
      variant: 128/64/32
      seed: 0
    - id: 3e19307e39d0
      variant: 128/64/32
      seed: 1
    - id: c8428af4a428
      variant: 128/64/32
      seed: 2
    - id: 72877c68a6f2
      variant: 128/64/32
      seed: 3
    - id: 5ee0257fcadf
      variant: 128/64/32
      seed: 4
    - id: 6f7ecaf5bb14
      variant: 128/64/32
      seed: 5
    - id: 9401b15f8518
      variant: 192/96
      seed: 0
    - id: a689a8eef52f
      variant: 192/96
      seed: 1
    - id: c9bb1dd1323f
      variant: 192/96
      seed: 2
    - id: 948d6e68115c
      variant: 192/96
      seed: 3
    - id: a90b0e67d234
      variant: 192/96
      seed: 4
    - id: 3d1112dcb4a4
      variant: 192/96
      seed: 5
    - id: 4cfe7cf3b429
      variant: 256/128
      seed: 0
    - id: 127206ebe316
      variant: 256/128
      seed: 1
    - id: 58b5aede869d
      variant: 256/128
      seed: 2
    - id: 4ea635e9541c
      variant: 256/128
      seed: 3
    - id: 444a16a2f5c4
      variant: 256/128
      seed: 4
    - id: e48e0707659e
      variant: 256/128
      seed: 5
    - id: be79eda20568
      variant: 256/128/64
      seed: 0
    - id: 1f356957d712
      variant: 256/128/64
      seed: 1
    - id: 4755835dd415
      variant: 256/128/64
      seed: 2
    - id: 5aba65e0f73a
      variant: 256/128/64
      seed: 3
    - id: 7eb031adf88f
      variant: 256/128/64
      seed: 4
    - id: b6274a572aa7
      variant: 256/128/64
      seed: 5
    - id: 10c95b540a87
      variant: 512/256
      seed: 0
    - id: cecd61b73bf5
      variant: 512/256
      seed: 1
    - id: 727a07e6ddc7
      variant: 512/256
      seed: 2
    - id: 7982e7494718
      variant: 512/256
      seed: 3
    - id: 800f6b0088c1
      variant: 512/256
      seed: 4
    - id: 40fe0839e84e
      variant: 512/256
      seed: 5
    - id: b37932639425
      variant: 512/256/128
      seed: 0
    - id: df8f2880e2f6
      variant: 512/256/128
      seed: 1
    - id: f772202b2173
      variant: 512/256/128
      seed: 2
    - id: 73fa4e50882a
      variant: 512/256/128
      seed: 3
    - id: 36dc257529d2
      variant: 512/256/128
      seed: 4
    - id: 3155258b2a30
      variant: 512/256/128
      seed: 5
  replay:
    title: Experience replay (paper Figs 1 and 2)
    seeds: 6
    set: {}
    spec:
      name: replay
      title: Experience replay (paper Figs 1 and 2)
      description: 256/128 with replay (65536, batch 32) and without (the last 32
        transitions)
      paper: true
      preset: paper
      seeds: 6
      variants:
      - label: replay
        set: {}
      - label: no replay
        set:
          memory_size: 32
          batch_size: 32
          learning_starts: 32
      paper_says: 'We disable the experience replay of the best-performing 256/128
        model and did another 6 times of train/test for comparison. [...] Instability
        is obvious in both training and test. Performance is also much worse than
        Fig 1. (Fig 1: the 256/128 with replay, test 283.)'
      findings:
      - claim: with experience replay the agent solves the task (test mean >= 200)
        solved:
        - replay
      - claim: experience replay beats training on the last 32 transitions
        better:
        - replay
        - no replay
      figures:
      - kind: run_curve
        variant: replay
        paper_figure: Fig 1
      - kind: run_curve
        variant: no replay
        paper_figure: Fig 2
      - kind: box
      - kind: mean_curves
    runs:
    - id: 4cfe7cf3b429
      variant: replay
      seed: 0
    - id: 127206ebe316
      variant: replay
      seed: 1
    - id: 58b5aede869d
      variant: replay
      seed: 2
    - id: 4ea635e9541c
      variant: replay
      seed: 3
    - id: 444a16a2f5c4
      variant: replay
      seed: 4
    - id: e48e0707659e
      variant: replay
      seed: 5
    - id: 83e589a9f507
      variant: no replay
      seed: 0
    - id: 6dce7b8d8fcc
      variant: no replay
      seed: 1
    - id: 8e5a43cf8446
      variant: no replay
      seed: 2
    - id: 31f0eea6b73f
      variant: no replay
      seed: 3
    - id: 7787f2bd6653
      variant: no replay
      seed: 4
    - id: 28d9897aaabf
      variant: no replay
      seed: 5
