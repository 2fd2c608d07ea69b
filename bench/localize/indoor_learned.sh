#!/usr/bin/env bash
# DensePE with a learned dense descriptor (docs/INDOOR.md, "A learned dense descriptor"): a
# training building of another seed (vloc-synth --seed 2 --queries 300: other rooms, belongings
# and posters than the evaluated seed 1), a two-level network trained on the CPU on its
# database images (homography pairs) and on its queries against the database images that see
# their reference points (3D pairs; scripts/train_dense_net.py), then SparsePE, DensePE and the
# learned rows through Makefile.eval on building-small, and the candidate oracle of each.
#   bash bench/localize/indoor_learned.sh [STEPS=3000] [OUT=out]   (about 50 minutes on 2 cores)
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
steps="${1:-3000}"
out="${2:-out}"
cd "$root"
make -f Makefile.eval build >/dev/null
# The trainer's one package beyond the project's (scripts/packages.txt): Debian's PyTorch, CPU.
/usr/bin/python3 -c "import torch" 2>/dev/null ||
  { apt-get install -y python3-torch >/dev/null || sudo apt-get install -y python3-torch >/dev/null; }
train="data/building-small-seed2-q300"
if [[ ! -f "$train/synth.json" ]]; then
  build/stages/synth/vloc-synth --scene building --size small --seed 2 --queries 300 -o "$train"
fi
net="$out/dense-net/dense-seed2-$steps.onnx"
mkdir -p "$(dirname "$net")"
if [[ ! -f "$net" ]]; then
  /usr/bin/python3 scripts/train_dense_net.py --dataset "$train" --output "$net" --steps "$steps" \
    --batch 2 --pairs-3d 2
fi
make -f Makefile.eval DATASET=data/building-small OUT="$out" DENSE_NET="$net" \
  PIPELINES="indoor-sparse indoor-dense indoor-warp indoor-learned"
run="$out/building-small-default"
echo
/usr/bin/python3 bench/localize/candidates_oracle.py data/building-small/ground_truth/query_poses.txt \
  SparsePE="$run/indoor-sparse/lr-rgbd.jsonl" DensePE="$run/indoor-dense/lr-rgbd.jsonl" \
  DensePE-learned="$run/indoor-learned/lr-rgbd.jsonl"
