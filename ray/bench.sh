#!/bin/sh
# Throughput of a seed matrix: runs per minute with the local engine, and with the Ray
# engine on one and on two Ray nodes of this one machine (the same cores in total, so the
# difference is Ray's overhead), and Ray on two nodes at several task sizes; then the same
# seeds as a sweep (`lcsim sweep`, the server's sweeps' path: whole runs, batched as they
# come) locally and on the two nodes.
# The README's "Scale-out on Ray" figures come from this script.
#
#   sh ray/bench.sh [LCSIM] [SEEDS] [DURATION]      (defaults: target-dir lcsim, 0..200, 30)
#
# Everything runs inside namespaces of its own (`unshare --net --pid`, only `lo` up): Ray
# binds the machine's interface address otherwise, and every Ray process dies with the
# namespace. Needs root (or user namespaces) and `make setup` (Ray in .venv).
set -eu
REPO=$(cd "$(dirname "$0")/.." && pwd)
LCSIM=${1:-${CARGO_TARGET_DIR:-$REPO/target}/debug/lcsim}
SEEDS=${2:-0..200}
DURATION=${3:-30}
[ -x "$LCSIM" ] || { echo "bench.sh: no lcsim at $LCSIM (cargo build first)" >&2; exit 2; }
[ -x "$REPO/.venv/bin/ray" ] || { echo "bench.sh: no Ray in .venv: run make setup" >&2; exit 2; }
export LCSIM SEEDS DURATION VENV="$REPO/.venv"
exec unshare --net --pid --fork --mount-proc sh -eu -c '
ip link set lo up
export RAY_USAGE_STATS_ENABLED=0 LCSIM_PYTHON="$VENV/bin/python"
RAY="$VENV/bin/ray"
DIR=$(mktemp -d)
trap "\"$RAY\" stop --force > /dev/null 2>&1 || true; rm -rf \"$DIR\"" EXIT
NODE="--node-ip-address 127.0.0.1 --object-store-memory 100000000 --disable-usage-stats"
echo "machine: $(nproc) cores, $(free -g | awk "/Mem:/{print \$2}") GiB; lcsim $LCSIM"
echo "matrix: seeds $SEEDS, one controller (cdt-apf-mpc), $DURATION s per run"

# The runs/min figure lcsim prints at the end of a report.
measure() { # label, then lcsim report flags
    label=$1; shift
    rate=$("$LCSIM" report --seeds "$SEEDS" --duration "$DURATION" --out "$DIR/out" "$@" \
        2> "$DIR/err" | sed -n "s/.* runs in \([0-9]*\) s (\([0-9]*\) runs\/min.*/\2 runs\/min (\1 s)/p")
    [ -n "$rate" ] || { cat "$DIR/err" >&2; exit 1; }
    # Other processes on the machine skew the figures: the load average says how much.
    printf "%-48s %-22s load %s\n" "$label" "$rate" "$(cut -d" " -f1 /proc/loadavg)"
}

measure "local engine, --workers 2" --workers 2

"$RAY" start --head --port 6379 --num-cpus 2 --include-dashboard=false $NODE \
    --temp-dir "$DIR/ray-head" > /dev/null 2>&1
measure "Ray, 1 node x 2 CPUs, 10 runs x 1 worker/task" \
    --engine ray --address 127.0.0.1:6379 --workers 1 --runs-per-task 10
measure "Ray, 1 node x 2 CPUs, 10 runs x 2 workers/task" \
    --engine ray --address 127.0.0.1:6379 --workers 2 --runs-per-task 10
"$RAY" stop --force > /dev/null 2>&1

"$RAY" start --head --port 6379 --num-cpus 1 --include-dashboard=false $NODE \
    --temp-dir "$DIR/ray-head" > /dev/null 2>&1
"$RAY" start --address 127.0.0.1:6379 --num-cpus 1 $NODE \
    --temp-dir "$DIR/ray-w2" > /dev/null 2>&1
for r in 1 10 40; do
    measure "Ray, 2 nodes x 1 CPU, $r runs x 1 worker/task" \
        --engine ray --address 127.0.0.1:6379 --workers 1 --runs-per-task $r
done

# The same seeds as one sweep request (what POST /api/sweeps takes).
first=${SEEDS%%..*}; end=${SEEDS##*..}
scenarios=$(seq -s, "$first" $((end - 1)) | sed "s/\([0-9]*\)/\"seed:\1\"/g")
echo "{\"scenarios\": [$scenarios], \"world\": \"sumo\", \"duration_s\": $DURATION}" > "$DIR/sweep.json"
sweep() { # label, then lcsim sweep flags
    label=$1; shift
    rate=$("$LCSIM" sweep "$DIR/sweep.json" --out "$DIR/sweep" "$@" 2> "$DIR/err" \
        | sed -n "s/.* runs in \([0-9]*\) s (\([0-9]*\) runs\/min.*/\2 runs\/min (\1 s)/p")
    [ -n "$rate" ] || { cat "$DIR/err" >&2; exit 1; }
    printf "%-48s %-22s load %s\n" "$label" "$rate" "$(cut -d" " -f1 /proc/loadavg)"
}
sweep "sweep, Ray, 2 nodes x 1 CPU, 10 runs x 1 worker/task" \
    --engine ray --address 127.0.0.1:6379 --workers 1 --runs-per-task 10
"$RAY" stop --force > /dev/null 2>&1
sweep "sweep, local, --workers 2" --workers 2
'
