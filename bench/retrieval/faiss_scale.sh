#!/usr/bin/env bash
# FAISS at 10^6 images on generated descriptors (see bench/retrieval/faiss_scale.cc for the
# model): recall@100 of approximate search against exact, index memory, ms per query.
#
#   bench/retrieval/faiss_scale.sh [N=1000000] [D=4096] [M=300] [FACTORY@SETTING,... ...]
#   (SETTING: an nprobe, FAISS parameters joined by "+", or blas_bs=N; the defaults and the
#   measured table: docs/SCALE.md)
#
# FAISS trains and adds through BLAS. Debian's ATLAS is single-threaded and makes this run
# take an hour on 2 cores; with libopenblas0-pthread installed (apt) it is used for this run
# only (LD_LIBRARY_PATH). Installing it also makes it the system's libblas.so.3 (apt's
# alternatives); `update-alternatives --set libblas.so.3-x86_64-linux-gnu
# /usr/lib/x86_64-linux-gnu/atlas/libblas.so.3` gives the system ATLAS back.
set -euo pipefail
BUILD="${BUILD:-build}"
OPENBLAS=/usr/lib/x86_64-linux-gnu/openblas-pthread
if [[ -f "$OPENBLAS/libblas.so.3" ]]; then
  export LD_LIBRARY_PATH="$OPENBLAS${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
  echo "BLAS: OpenBLAS ($OPENBLAS)"
else
  echo "BLAS: the system's (install libopenblas0-pthread for a faster run)"
fi
N="${1:-1000000}"; D="${2:-4096}"; M="${3:-300}"
shift $(( $# < 3 ? $# : 3 ))
/usr/bin/time -f "wall %e s, peak %M kB" "$BUILD/bench/retrieval/bench_faiss_scale" "$N" "$D" "$M" "$@"
