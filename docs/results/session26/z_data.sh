# Sourced by trainS.sh and finetune.sh (from the repository root): checks the release binary
# and sets Z_DIRS, the data directories of Z's command (session21/trainZ.sh, session25/trainP.sh),
# one per line.
[ -x target/release/hamlet ] || { echo "needs target/release/hamlet (cargo build --release)" >&2; exit 1; }
Z_DATA_ROOT=runs/data/s19
[ -d $Z_DATA_ROOT/r3 ] || { echo "needs the data of $Z_DATA_ROOT: run docs/results/session23/demos.sh, then dagger.sh" >&2; exit 1; }
Z_DIRS=$(ls -d $Z_DATA_ROOT/clean/* $Z_DATA_ROOT/noisy/* $Z_DATA_ROOT/r1/* $Z_DATA_ROOT/r2/* $Z_DATA_ROOT/r3/* \
  $Z_DATA_ROOT/pm/a $Z_DATA_ROOT/pm/b runs/data/s20/pm/* runs/data/s21/pm/*)
