# CSV always; wandb offline unless WANDB_MODE says otherwise (sync later with `wandb sync`).
backends: [csv, wandb]
project: bimanual
