#!/usr/bin/env bash
# The worked example of "bring your own policy": LeRobot's ACT, trained by lerobot-train on the
# benchmark's zero-noise LeRobot export at our ACT's sizes and budget=cpu sample count (10 000
# steps of batch 256 = 2.56 M samples), scored under the benchmark's protocol beside our ACT.
#
#   tools/lerobot_act_example.sh train   # export if missing, then train (resumes its last checkpoint)
#   tools/lerobot_act_example.sh carry   # copy the last checkpoint to results/checkpoints/ (commit it)
#   tools/lerobot_act_example.sh score   # evaluate.py policy=lerobot:<final> -> results/cpu/lerobot_act/...
#
# Runs in the interop venv (tests/interop/lerobot_venv.py builds it); one thread.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=$(.venv/bin/python tests/interop/lerobot_venv.py)
BIN=$(dirname "$PY")
WORK=outputs/lerobot_example
EXPORT=$WORK/export_zero_noise
OUT=$WORK/act_zero_noise_seed0
CARRY=results/checkpoints/lerobot_act/zero_noise_seed0
STEPS=10000
export HF_HUB_OFFLINE=1 HF_HOME=$WORK/hf OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 WANDB_MODE=disabled

case "${1:-}" in
train)
  [ -f "$EXPORT/meta/info.json" ] || .venv/bin/python -m bimanual.export format=lerobot env=zero_noise out="$EXPORT"
  if [ ! -e "$OUT/checkpoints/last" ] && [ -d "$CARRY" ]; then  # a new machine: the carried one
    step=$(basename "$(ls -d "$CARRY"/0* | tail -1)")
    mkdir -p "$OUT/checkpoints" && cp -r "$CARRY/$step" "$OUT/checkpoints/" && ln -sfn "$step" "$OUT/checkpoints/last"
  fi
  if [ -f "$OUT/checkpoints/last/pretrained_model/train_config.json" ]; then
    exec "$BIN/lerobot-train" --config_path="$OUT/checkpoints/last/pretrained_model/train_config.json" --resume=true
  fi
  exec "$BIN/lerobot-train" --dataset.repo_id=local/bimanual_zero_noise --dataset.root="$EXPORT" \
    --policy.type=act --policy.push_to_hub=false --policy.device=cpu \
    --policy.dim_model=128 --policy.n_heads=4 --policy.dim_feedforward=512 \
    --policy.n_encoder_layers=1 --policy.n_decoder_layers=1 --policy.n_vae_encoder_layers=1 \
    --policy.latent_dim=8 --policy.kl_weight=100 --policy.dropout=0.1 \
    --policy.chunk_size=8 --policy.n_action_steps=4 \
    --policy.optimizer_lr=1e-4 --policy.optimizer_weight_decay=1e-4 \
    '--policy.normalization_mapping={"STATE": "MIN_MAX", "ENV": "MIN_MAX", "ACTION": "MIN_MAX"}' \
    --batch_size=256 --steps=$STEPS --save_freq=500 --log_freq=50 --num_workers=0 --seed=0 \
    --output_dir="$OUT" ;;
carry)
  last=$(readlink "$OUT/checkpoints/last")
  rm -rf "$CARRY" && mkdir -p "$CARRY" && cp -r "$OUT/checkpoints/$last" "$CARRY/"
  echo "carried $OUT/checkpoints/$last -> $CARRY" ;;
score)
  exec "$PY" evaluate.py "policy=lerobot:$OUT/checkpoints/last/pretrained_model" label=lerobot_act \
    budget=cpu out=results/cpu/lerobot_act/zero_noise/cpu/demos200_seed0 ;;
*) echo "usage: $0 train | carry | score" >&2; exit 2 ;;
esac
