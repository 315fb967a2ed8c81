#!/usr/bin/env bash
# The sweep over MPI (issue #13): `mpirun -n 2` gives the table of 1 and 2 threads, bit for bit
# (every column but run_time_s), failing points included; an error on the ranks ends the job
# with the exit code and message of one process, never a hang.
#   tests/mpi/test_mpi_sweep.sh IBRSIM MPIEXEC SOURCE_DIR
set -euo pipefail
ibrsim=$1 mpiexec=$2 src=$3
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# CI runs as root in a container: OpenMPI refuses root without these, and may have no network
# interface besides loopback (shared memory and loopback TCP only).
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_btl=self,vader,tcp \
  OMPI_MCA_btl_vader_single_copy_mechanism=none OMPI_MCA_rmaps_base_oversubscribe=1
mpirun=("$mpiexec" -n 2 --oversubscribe)

cat >"$work/s.toml" <<TOML
scenario = "$src/cases/paper/case2.toml"
study = "cct"
[options]
tol_s = 1e-3
[axes]
"converter.gfl.pll.kp" = { from = 10.0, to = 40.0, num = 5 }
"converter.gfl.pll.ki" = [100.0, 200.0, -1.0]
TOML
fail() { echo "FAIL: $*" >&2; exit 1; }
"$ibrsim" sweep "$work/s.toml" --out "$work/t1" --threads 1 >/dev/null
"$ibrsim" sweep "$work/s.toml" --out "$work/t2" --threads 2 >/dev/null
timeout 300 "${mpirun[@]}" "$ibrsim" sweep "$work/s.toml" --out "$work/mpi" >"$work/mpi.out" \
  || fail "mpirun -n 2 exited $?: $(cat "$work/mpi.out")"
grep -q "and 1 MPI ranks" "$work/mpi.out" || fail "rank 0 did not see the other rank: $(cat "$work/mpi.out")"
strip() { sed 's/,[^,]*$//' "$1"; }
[ "$(wc -l <"$work/mpi/results.csv")" -eq 16 ] || fail "expected 15 rows and a header"
diff <(strip "$work/t1/results.csv") <(strip "$work/t2/results.csv") || fail "1 and 2 threads differ"
diff <(strip "$work/t1/results.csv") <(strip "$work/mpi/results.csv") || fail "MPI differs from 1 thread"
[ "$(grep -c ',input_error,' "$work/mpi/results.csv")" -eq 5 ] || fail "the 5 failing points are not rows"

# A bad sweep file: exit 2 with the file's line, from mpirun as from one process.
printf 'scenario = "%s/cases/paper/case2.toml"\n[axes]\n"converter.gfl.pll.kp" = 3\n' "$src" >"$work/bad.toml"
rc=0
timeout 120 "${mpirun[@]}" "$ibrsim" sweep "$work/bad.toml" --out "$work/bad" >"$work/bad.out" 2>&1 || rc=$?
[ "$rc" -eq 2 ] || fail "a bad sweep file under mpirun exited $rc, expected 2: $(cat "$work/bad.out")"
grep -q "bad.toml:3: axes.converter.gfl.pll.kp: expected a list" "$work/bad.out" \
  || fail "no located message: $(cat "$work/bad.out")"
echo "mpi sweep: 15 points identical from 1 thread, 2 threads and mpirun -n 2; bad input exit 2"
