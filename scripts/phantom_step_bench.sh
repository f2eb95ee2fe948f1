#!/usr/bin/env bash
# Time per full step on Phantom's own r2sphere t = 0 dump and .in (N = 32 799, barotropic,
# self-gravity, global dt), as Phantom's reference figures were taken: a run of NMAX steps minus
# a nmax = 0 run (start-up: reading, tree, first derivatives). Best of REPS (the machine's
# wall-clock noise is ±10–30%).
#   bash scripts/phantom_step_bench.sh [THREADS] [NMAX] [REPS]
set -euo pipefail
cd "$(dirname "$0")/.."
T=${1:-2}; N=${2:-20}; R=${3:-3}
REF=${SPH_REFERENCE_DIR:-../shared/reference/phantom}
[ -f "$REF/r2sphere_n30k_dump00000_t0" ] || { echo "error: $REF/r2sphere_n30k_dump00000_t0 not found" >&2; exit 2; }
cargo build --release -q
D=$(mktemp -d)
trap 'rm -rf "$D"' EXIT
wall() { # nmax -> wall seconds of one run
    cp "$REF/r2sphere_n30k_dump00000_t0" "$D/r2sphere_00000"
    sed -e "s/dumpfile = .*/dumpfile =  r2sphere_00000   ! dump file to start from/" \
        -e "s/nmax = .*! maximum/nmax = $1    ! maximum/" "$REF/r2sphere_gts_n30k_run.in" > "$D/a.in"
    (cd "$D" && RAYON_NUM_THREADS=$T /usr/bin/time -f "%e" "$OLDPWD/target/release/sph" run -q a.in 2>&1 >/dev/null | tail -1)
}
best0=1e9; bestn=1e9
for _ in $(seq "$R"); do
    w0=$(wall 0); wn=$(wall "$N")
    best0=$(echo "$w0 $best0" | awk '{print ($1<$2)?$1:$2}')
    bestn=$(echo "$wn $bestn" | awk '{print ($1<$2)?$1:$2}')
done
echo "$T threads: start-up $best0 s, $N steps $bestn s" | awk -v n="$N" -v b0="$best0" -v bn="$bestn" \
    '{s=(bn-b0)/n; printf "%s -> %.3f s per step, %.3e particle-updates/s (Phantom: 0.281 s on 2 threads, 0.553 s on 1)\n", $0, s, 32799/s}'
