# Sourced (from the repository root) by session 49's scripts: SOUP0, session 44's built-in model
# (the parent of every session 49 run), taken from git as f16 (SOUP0_F16) and f32 (SOUP0_F32),
# so the scripts give the same runs whatever the built-in model is now.
#   make_soup0   makes both when missing
SOUP0_COMMIT=d33d37de41d78d80a5610891ffc4d7c8ca53530f
SOUP0_F16=runs/s49/soup0-f16
SOUP0_F32=runs/s49/soup0-f32
make_soup0() {
  [ -f $SOUP0_F32/model.safetensors ] && return 0
  mkdir -p $SOUP0_F16
  for f in config.json model.safetensors stats.json tokenizer.json; do
    git show $SOUP0_COMMIT:src/model/builtin/$f > $SOUP0_F16/$f
  done
  target/release/hamlet model convert $SOUP0_F16 --out $SOUP0_F32 --dtype f32 > /dev/null
}
