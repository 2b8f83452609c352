# @package _global_
# paper_comparison with small models (conf/smoke/<model>.yaml) on seeds 0-2: a quick check
# of the reproduction pipeline, never compared with full-scale runs (its own name).
defaults:
  - paper_comparison
  - optional /smoke: ${model}
name: paper_comparison_quick
hydra:
  sweeper:
    params:
      seed: range(0,3)
