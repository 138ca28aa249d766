#!/usr/bin/env bash
# The built-in model's Cover-and-Stack on the layouts of its own training demonstrations:
# hamlet_sim.record resets episode i with seed S + i, and so does hamlet_client.eval's trial i,
# so `--seed 1000` replays the 50 clean demonstrations' layouts (runs/data/s19/clean) and
# `--seed 4000` the first 50 of the 200 noisy ones (runs/data/s19/noisy), both in the training
# data of every run since session 19. Served as `hamlet serve` with no flags serves it.
# Results in runs/s19/eval-BI-train-{1000,4000}.txt; the two run side by side (2 cores).
set -euo pipefail
cd "$(dirname "$0")/../../.."
docs/results/session19/evaldir.sh BI-train src/model/builtin 51281 4000 CoverAndStack &
docs/results/session19/evaldir.sh BI-train src/model/builtin 51282 1000 CoverAndStack &
wait
