# Experiment 1 of the paper (Fig 3): ten network sizes, 6 trainings each.
name: netsize
title: Network size (paper Fig 3)
description: ten hidden-layer shapes, the paper's defaults otherwise
paper: true
preset: paper
seeds: 6
variants:
  - {label: 32/16, set: {hidden_sizes: [32, 16]}}
  - {label: 64/32, set: {hidden_sizes: [64, 32]}}
  - {label: 96/48, set: {hidden_sizes: [96, 48]}}
  - {label: 128/64, set: {hidden_sizes: [128, 64]}}
  - {label: 128/64/32, set: {hidden_sizes: [128, 64, 32]}}
  - {label: 192/96, set: {hidden_sizes: [192, 96]}}
  - {label: 256/128, set: {hidden_sizes: [256, 128]}}
  - {label: 256/128/64, set: {hidden_sizes: [256, 128, 64]}}
  # the paper trained the two largest networks 500 episodes longer
  - {label: 512/256, set: {hidden_sizes: [512, 256], episodes: 2500}}
  - {label: 512/256/128, set: {hidden_sizes: [512, 256, 128], episodes: 2500}}
paper_says: Our best models include a 256/128 model achieving mean test reward of 283 [...] A 512-256 network also achieves a mean test reward of 284. [...] The advantage of larger hidden layers is clear, but it is a surprise that a deeper 3-layer network performs worse and more unstable [...] than their corresponding 2-layer networks. (6 trainings per size; 512/256 and 512/256/128 trained 2,500 episodes.)
findings:
  - claim: larger hidden layers do better (256/128 beats 32/16)
    better: [256/128, 32/16]
  - claim: a 3-layer network does worse than its 2-layer counterpart
    better: [[128/64, 128/64/32], [256/128, 256/128/64], [512/256, 512/256/128]]
  - claim: 512/256 performs at the level of 256/128
    similar: [512/256, 256/128]
  - claim: the best network is 256/128 or 512/256
    best: [256/128, 512/256]
figures:
  - kind: box
    paper_figure: Fig 3
    extra: [{experiment: replay, variant: no replay}]
  - kind: mean_curves
