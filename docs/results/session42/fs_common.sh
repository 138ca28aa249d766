# Sourced (from the repository root) by the scripts that train on session 42's data:
# session42/trainFS.sh, session46/train_parts.sh and session46/fresh_head.sh.
#   FS_DATA       the --data list: s19 clean/{Cover,Swap}, noisy/{Cover,Swap}, pm/a, pm/b (Cover
#                 place-miss), s20 pm/Swap, s38 gm/{Cover,Swap}, then the nine settled
#                 Pick-and-Place sets (session42/record_fs.sh); --data-repeat lists follow it
#   LSM_F32       session 38's built-in model (`LSM` step 8000) as f32, the init of the FS runs
#   make_lsm_f32  makes LSM_F32 when missing, from the last commit that shipped it (session 44
#                 made the mean of it and FS0 the built-in model)
S=runs/data/s41/settle
FS_DATA=$(printf '%s\n' runs/data/s19/{clean,noisy}/{CoverAndStack,SwapCubes} runs/data/s19/pm/{a,b} \
  runs/data/s20/pm/SwapCubes runs/data/s38/gm/{CoverAndStack,SwapCubes} \
  $S/{clean,noisy}/{PickPlaceTwice,PickPlaceThrice} $S/pm/{PickPlaceTwice,PickPlaceThrice-a,PickPlaceThrice-b} \
  $S/gm/{PickPlaceTwice,PickPlaceThrice} | paste -sd,)
unset S
LSM_F32=runs/s42/builtin-f32
make_lsm_f32() {
  [ -f $LSM_F32/model.safetensors ] && return 0
  mkdir -p runs/s42/lsm-f16
  for f in config.json model.safetensors stats.json tokenizer.json; do
    git show 67e6aec7b800cd4b96eb0db1070ad5ebe0720b7b:src/model/builtin/$f > runs/s42/lsm-f16/$f
  done
  target/release/hamlet model convert runs/s42/lsm-f16 --out $LSM_F32 --dtype f32 > /dev/null
}
