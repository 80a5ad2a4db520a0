iterations: 100000     # gradient steps of batch 128 (ref §6.1)
