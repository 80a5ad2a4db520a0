# @package _global_
# One run at the paper's budget with 200 demos, as `make train` runs BC; the campaign
# `paper_bc` runs BC's seeds 0-4 (and the realistic scene's 0-2) with it.
defaults:
  - override /budget: paper
demos: 200
