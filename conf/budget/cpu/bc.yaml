iterations: 100000     # cuts nothing: the paper's budget fits one core (~15-19 min)
