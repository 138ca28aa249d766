#!/usr/bin/env bash
# Session 46: is the state ignored because of how the head was trained, or whatever the data?
# Sessions 43–44: the built-in model steers x, y by the images (its actions move ~0.5 % as much
# as the expert's when only the given state moves), and 3000 steps of fine-tuning with the state
# always given, even at 10× the learning rate, do not change that. Every head since session 24
# was trained from its first step with the state zeroed in 30 % of samples. Here a fresh head
# (action head and memory made anew by fill_missing_tensors) on the built-in model's frozen
# backbone is trained as the single-frame base stage (session31/base.sh's settings: lr 1e-3,
# warm-up 5 %, seed 31) on session 42's data, side by side, one thread each:
#   FB0: --state-dropout 0 (the state always given);  FB3: --state-dropout 0.3 (the chain's).
# Both read the session-45 feature cache (same backbone, same frames). Then
# state_sensitivity.py on each (session43/sensitivity.sh).
# Usage: [STEPS=N] fresh_head.sh  → runs/s46/{FB0,FB3} (+ .log), runs/s43/sens-FB{0,3}.txt
set -euo pipefail
cd "$(dirname "$0")/../../.."
. .venv/bin/activate
. docs/results/session42/fs_common.sh
make_lsm_f32
L=$LSM_F32 B=runs/s46/lsm-backbone
if [ ! -f $B/model.safetensors ]; then
  # a random-init checkpoint of the built-in model's config, its backbone (and the scene stage's
  # probes) replaced by the built-in model's, the normalization kept
  rm -rf $B.init && target/release/hamlet model init --config $L/config.json --out $B.init --seed 31 > /dev/null
  mkdir -p $B && cp $L/{config.json,stats.json,tokenizer.json} $B/
  python - $B.init/model.safetensors $L/model.safetensors $B/model.safetensors <<'PY'
import sys
from safetensors.numpy import load_file, save_file
fresh, trained = load_file(sys.argv[1]), load_file(sys.argv[2])
assert fresh.keys() <= trained.keys(), sorted(fresh.keys() - trained.keys())
kept = [k for k in trained if k.startswith(("backbone.", "scene_probe."))]
fresh.update({k: trained[k] for k in kept})
save_file(fresh, sys.argv[3])
print(f"{len(kept)} backbone and probe tensors from the built-in model's parent, {len(fresh) - len(kept)} fresh")
PY
  rm -rf $B.init
fi
DATA=$FS_DATA
for R in FB0:0 FB3:0.3; do
  N=${R%%:*}
  [ -f runs/s46/$N/model.safetensors ] && continue
  target/release/hamlet train base --init $B --keep-stats --data "$DATA" --out runs/s46/$N \
    --freeze backbone. --state-dropout ${R#*:} --lr 1e-3 --warmup-ratio 0.05 --seed 31 \
    --steps "${STEPS:-8000}" --cache-dtype f16 --feature-cache runs/fc --checkpoint-every 2000 \
    --keep-checkpoints --threads 1 --no-progress > runs/s46/$N.log 2>&1 &
done
wait
tail -n 1 runs/s46/FB0.log runs/s46/FB3.log
bash docs/results/session43/sensitivity.sh 53800 FB0 runs/s46/FB0 &
bash docs/results/session43/sensitivity.sh 53810 FB3 runs/s46/FB3 &
wait
