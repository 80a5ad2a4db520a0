rounds: 40
rollouts_per_round: 16       # the reference collected about 16 rollouts per round (ref §6.2)
epochs: 64                   # full passes over the aggregate per refit
max_updates_per_round: null  # no cap
