# @package _global_
# budget=paper (the default): the paper's training budgets (ref §6.7), one file per algorithm
# in budget/paper/. ACT, Diffusion (and IBC) at these budgets are GPU runs.
