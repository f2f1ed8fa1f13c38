#!/bin/bash
# The bake-off under uncertainty (docs/uncertainty.md): every detector on default, unseen,
# household and the clutter suites with 16 samples per executed grasp at `typical`, and how the
# mean p's interval narrows as the samples grow. Run from the repository root after
# `cargo build --release`; outputs under logs/bake/ (git-ignored); `tools/bakeoff.py` tabulates.
cd "$(dirname "$0")/.."
G=${G:-target/release/graspsim}
B=${B:-logs/bake}
MODEL=${MODEL:-models/graspingnet.safetensors}
mkdir -p $B
for s in default unseen household pile packed; do
  for d in pso-cnn antipodal grid-cnn random; do
    echo "== $s $d $(date +%T)"
    $G run scenes/$s.toml --detector $d --model $MODEL --samples 16 --uncertainty typical --no-record --jobs 2 --out $B/$s-$d > $B/$s-$d.txt 2>&1
  done
done
for n in 4 8 32 64; do
  echo "== default pso-cnn n=$n $(date +%T)"
  $G run scenes/default.toml --model $MODEL --samples $n --uncertainty typical --no-record --jobs 2 --out $B/n$n > $B/n$n.txt 2>&1
done
echo "== done $(date +%T)"
