#!/usr/bin/env bash
# The sweep's scaling over MPI ranks (issue #13 goal: 1 -> 2 ranks at least 1.7x on a 200-point
# CCT sweep): the same sweep from one process with one thread, then from mpirun -n 2, 3, ...
# with one thread per rank. docs/CLUSTER.md has the numbers of this machine.
#   bench/mpi_scaling.sh [BUILD_DIR] [MAX_RANKS]
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
max=${2:-2}
ibrsim="$build/bin/ibrsim"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 \
  OMPI_MCA_btl_vader_single_copy_mechanism=none
sweep=cases/studies/bench_case2_cct200.toml  # also BM_SweepCct200
seconds() { local t0 t1; t0=$(date +%s.%N); "$@" >/dev/null; t1=$(date +%s.%N); awk "BEGIN { print $t1 - $t0 }"; }
# mpirun's own start (about 0.5 s here) is in every MPI time: the speed-up is against one rank
# under mpirun, and the plain process is shown beside.
plain=$(seconds "$ibrsim" sweep "$sweep" --out "$work/plain" --threads 1)
printf 'one process, 1 thread:  %6.2f s (no mpirun)\n' "$plain"
one=$(seconds mpirun -n 1 "$ibrsim" sweep "$sweep" --out "$work/one")
printf 'mpirun -n 1:            %6.2f s\n' "$one"
for n in $(seq 2 "$max"); do
  t=$(seconds mpirun -n "$n" --oversubscribe "$ibrsim" sweep "$sweep" --out "$work/mpi$n")
  printf 'mpirun -n %d:            %6.2f s  speed-up %.2fx\n' "$n" "$t" "$(awk "BEGIN { print $one / $t }")"
  diff <(sed 's/,[^,]*$//' "$work/one/results.csv") <(sed 's/,[^,]*$//' "$work/mpi$n/results.csv") >/dev/null \
    || { echo "the tables differ" >&2; exit 1; }
done
