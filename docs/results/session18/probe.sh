#!/usr/bin/env bash
# usage: probe.sh CKPT_DIR OUT_TXT  (Cover-and-Stack only, 2400 layouts fitted on 2000)
set -euo pipefail
cd "$(dirname "$0")/../../.." && . .venv/bin/activate
mkdir -p runs/s18
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1
PROBE_NEAR=${PROBE_NEAR:-1500} PROBE_LAYOUTS=${PROBE_LAYOUTS:-2400} PROBE_TRAIN=${PROBE_TRAIN:-2000} /usr/bin/time -f "%e s" python docs/results/diagnostics/scene_probe.py "$1" CoverAndStack > "$2" 2>&1
