# Its own config directory (like evaluate.py's). `python -m sweeps.report [runs=outputs/runs]
# [out=outputs/report] [bootstrap.resamples=N] ...`: the paper's tables and figures from the
# logged runs of train.py, as Markdown/CSV/LaTeX tables, PNG/SVG figures and one index.html.
defaults:
  - override hydra/job_logging: stdout
  - _self_

runs: outputs/runs    # a folder of run directories, or a list: runs=[outputs/runs,outputs/runs8]
out: outputs/report   # replaced as a whole, and only by a complete report
seed: 0               # seeds the bootstrap resampling and the Wasserstein subsamples
docs: []              # Markdown files whose generated blocks are refilled from this report's tables:
                      # docs=[README.md,docs/results.md] (each block's first line names its table)

bootstrap:
  resamples: 2000     # percentile bootstrap over runs (seeds / design rows)
  level: 0.95

wasserstein:
  env: zero_noise     # the paper's figure: zero noise, 200 demos
  demos: null         # null: the largest demo count with training runs in that env
  samples: 2000       # state-action pairs drawn from each side (policy, expert); exact OT

figures:
  formats: [png, svg]

videos:
  per_run: 3          # PNG strips (and their mp4s) of each run's videos/ shown; 0: none

hydra:
  output_subdir: null
  run:
    dir: .
  job:
    chdir: false

# The paper's normalised returns at 200 demos (its Table II, 10 seeds), shown beside ours in
# the results-at-a-glance table (tables/glance.md, the README's table)
paper:
  bc: {zero_noise: 0.43, low_noise: -0.05, high_noise: -0.55}
  ibc: {zero_noise: 0.40, low_noise: -1.35, high_noise: -2.46}
  dagger: {zero_noise: 0.42, low_noise: 0.39, high_noise: 0.39}
  gail: {zero_noise: 0.44, low_noise: 0.44, high_noise: 0.43}
  act: {zero_noise: 0.42, low_noise: 0.42, high_noise: 0.42}
  diffusion: {zero_noise: 0.45, low_noise: 0.44, high_noise: 0.43}
  expert: {zero_noise: 0.40, low_noise: 0.40, high_noise: 0.40}
