#!/bin/bash
# Re-measures the figures of the README and docs/ after a physics or model change (run from the repository root,
# on an otherwise idle machine, after `cargo build --release`; needs .ci/venv with pybullet and
# mujoco): runs, six detector seeds, clutter, cameras, detect/eval, the external examples, bench
# twice, the bake-off under uncertainty (tools/bakeoff.sh), and the cross-check on both object sets, with graspsim's moments in PyBullet and across
# drawn properties. detect/eval reads logs/label/default and logs/label/unseen, which the relabel
# (`graspsim label scenes/S.toml --out logs/label/S --update-ground-truth`) writes. Outputs under
# logs/rm/ (git-ignored); about 25 minutes here.
cd "$(dirname "$0")/.."
G=${G:-target/release/graspsim}
R=logs/rm
mkdir -p $R
t() { /usr/bin/time -f "%e s wall" "$@"; }
echo "== runs $(date +%T)"
for s in default unseen household; do
  for dk in "pso-cnn 1" "pso-cnn 3" "grid-cnn 1" "antipodal 1" "antipodal 3" "random 1"; do
    set -- $dk
    t $G run scenes/$s.toml --detector $1 --top-k $2 --jobs 2 --out $R/run-$s-$1-k$2 > $R/run-$s-$1-k$2.txt 2>&1
  done
  for seed in 1 2 3 4 5; do
    $G run scenes/$s.toml --seed $seed --jobs 2 --no-record --out $R/seed-$s-$seed > $R/seed-$s-$seed.txt 2>&1
  done
done
echo "== the real Robotiq 2F-85 $(date +%T)"
for d in pso-cnn antipodal grid-cnn random; do
  t $G run scenes/default-2f85.toml --detector $d --jobs 2 --no-record --out $R/run-default-2f85-$d > $R/run-default-2f85-$d.txt 2>&1
done
echo "== clutter $(date +%T)"
for s in pile packed; do
  for d in pso-cnn antipodal random; do
    t $G run scenes/$s.toml --detector $d --no-record --out $R/clutter-$s-$d > $R/clutter-$s-$d.txt 2>&1
  done
done
echo "== cameras $(date +%T)"
for s in cornell-like cornell-like-clean; do
  for seed in 0 1 2; do $G run scenes/$s.toml --seed $seed --jobs 2 --no-record --out $R/cam-$s-pso1-$seed > $R/cam-$s-pso1-$seed.txt 2>&1; done
  $G run scenes/$s.toml --top-k 3 --jobs 2 --no-record --out $R/cam-$s-pso3 > $R/cam-$s-pso3.txt 2>&1
  $G run scenes/$s.toml --detector antipodal --jobs 2 --no-record --out $R/cam-$s-anti1 > $R/cam-$s-anti1.txt 2>&1
  $G run scenes/$s.toml --detector antipodal --top-k 3 --jobs 2 --no-record --out $R/cam-$s-anti3 > $R/cam-$s-anti3.txt 2>&1
done
echo "== detect/eval $(date +%T)"
for s in default unseen; do
  for d in pso-cnn grid-cnn antipodal random; do
    $G detect logs/label/$s --detector $d --jobs 1 --json $R/det-$s-$d.jsonl > $R/det-$s-$d.txt 2>&1
    $G eval logs/label/$s --predictions $R/det-$s-$d.jsonl >> $R/det-$s-$d.txt 2>&1
  done
done
echo "== externals $(date +%T)"
$G run scenes/default.toml --detector "external:.ci/venv/bin/python examples/detectors/depth_antipodal.py" --no-record --out $R/ext-py > $R/ext-py.txt 2>&1
cargo build --release --example depth_antipodal -q 2>/dev/null
$G run scenes/default.toml --detector "external:target/release/examples/depth_antipodal" --no-record --out $R/ext-rs > $R/ext-rs.txt 2>&1
echo "== under uncertainty $(date +%T)"
G=$G B=$R/bake tools/bakeoff.sh > $R/bake.txt 2>&1
python3 tools/bakeoff.py $R/bake > $R/bake-tables.md
echo "== bench $(date +%T)"
$G bench > $R/bench1.txt 2>&1
$G bench > $R/bench2.txt 2>&1
echo "== crosscheck $(date +%T)"
.ci/venv/bin/python tools/crosscheck/crosscheck.py --graspsim $G --mujoco --out $R/cc0 > $R/cc0.txt 2>&1
.ci/venv/bin/python tools/crosscheck/crosscheck.py --graspsim $G --mujoco --set-seed 1 --out $R/cc1 > $R/cc1.txt 2>&1
.ci/venv/bin/python tools/crosscheck/crosscheck.py --graspsim $G --mujoco --pybullet-inertia graspsim --out $R/cc0-exact > $R/cc0-exact.txt 2>&1
echo "== properties $(date +%T)"
.ci/venv/bin/python tools/crosscheck/crosscheck.py --graspsim $G --mujoco --properties --out $R/cc0-prop > $R/cc0-prop.txt 2>&1
.ci/venv/bin/python tools/crosscheck/crosscheck.py --graspsim $G --mujoco --properties --set-seed 1 --out $R/cc1-prop > $R/cc1-prop.txt 2>&1
echo "== the real 2F-85 $(date +%T)"
.ci/venv/bin/python tools/crosscheck/crosscheck.py --graspsim $G --mujoco --hand robots/robotiq_2f85_ros.toml --out $R/cc0-2f85 > $R/cc0-2f85.txt 2>&1
.ci/venv/bin/python tools/crosscheck/crosscheck.py --graspsim $G --mujoco --hand robots/robotiq_2f85_ros.toml --set-seed 1 --out $R/cc1-2f85 > $R/cc1-2f85.txt 2>&1
.ci/venv/bin/python tools/crosscheck/crosscheck.py --graspsim $G --mujoco --small --hand robots/robotiq_2f140_ros.toml --out $R/small-2f140 > $R/small-2f140.txt 2>&1
echo "== all done $(date +%T)"
