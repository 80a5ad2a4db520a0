# @package _global_
# budget=smoke: tiny budgets that only prove the code path runs end to end (experiment=smoke).
