#!/usr/bin/env bash
# CI step (issue 23): a real two-node Ray cluster on loopback (head + one worker node, one
# CPU each, a temp dir and auth token of its own), the benchmark's --quick suite through it
# (equal to the local executor's records, wall_time aside), a two-seed quick training sweep
# through it (equal weights to the sequential sweep's), the scale benchmark's suite part on
# it; the cluster is stopped whatever happens (trap), by the process groups this script
# started (never `ray stop`, which would stop every Ray of the machine).
#   PYTHON=.venv/bin/python bash .ci/scale_out.sh      (from the repository root)
set -euo pipefail
cd "$(dirname "$0")/.."
SECONDS=0
PY=${PYTHON:-.venv/bin/python}
RAY="$(dirname "$PY")/ray"

work=$(mktemp -d /tmp/sftc-ci-XXXXXX)  # short: Ray's socket paths must stay < 108 bytes
pgids=()
stop_cluster() {
  for g in "${pgids[@]}"; do kill -TERM -- "-$g" 2>/dev/null || true; done
  for _ in $(seq 20); do
    alive=0
    for g in "${pgids[@]}"; do kill -0 -- "-$g" 2>/dev/null && alive=1; done
    [ "$alive" = 0 ] && break
    sleep 0.5
  done
  for g in "${pgids[@]}"; do kill -KILL -- "-$g" 2>/dev/null || true; done
  rm -rf "$work"
}
trap stop_cluster EXIT

export RAY_AUTH_TOKEN_PATH="$work/token"
(umask 077 && "$PY" -c "import secrets; print(secrets.token_hex(32))" > "$RAY_AUTH_TOKEN_PATH")
port=$("$PY" -c "import socket; s = socket.socket(); s.bind(('127.0.0.1', 0)); print(s.getsockname()[1])")
export RAY_ADDRESS="127.0.0.1:$port"

# each node in a session of its own (setsid): its pgid is its pid, the trap ends the group
setsid "$RAY" start --head --block --node-ip-address 127.0.0.1 --port "$port" --num-cpus 1 \
  --temp-dir "$work/ray" --disable-usage-stats --include-dashboard=false > "$work/head.log" 2>&1 &
pgids+=($!)
disown  # no job-control notice when the trap ends it
for _ in $(seq 120); do
  "$PY" -c "import socket; socket.create_connection(('127.0.0.1', $port), 1)" 2>/dev/null && break
  sleep 0.5
done
setsid "$RAY" start --address "$RAY_ADDRESS" --block --node-ip-address 127.0.0.1 --num-cpus 1 \
  --disable-usage-stats > "$work/worker.log" 2>&1 &
pgids+=($!)
disown
"$PY" - <<'EOF'
import time

import ray

ray.init(configure_logging=False, log_to_driver=False)  # RAY_ADDRESS
for _ in range(120):
    if len([n for n in ray.nodes() if n["Alive"]]) == 2:
        break
    time.sleep(0.5)
nodes = [n for n in ray.nodes() if n["Alive"]]
assert len(nodes) == 2, f"expected 2 Ray nodes, got {len(nodes)}"
print(f"ray cluster: {len(nodes)} nodes, {ray.cluster_resources()['CPU']:.0f} CPUs")
EOF

echo "-- the --quick suite: local, then the cluster (compared)"
"$PY" -m baselines.engine.chunks --executor local --quick --out "$work/local.jsonl"
"$PY" -m baselines.engine.chunks --executor ray --quick --out "$work/ray.jsonl" \
  --compare "$work/local.jsonl"

echo "-- a two-seed quick training sweep: sequential, then the cluster (weights compared)"
sweep=(--algo ppo --base ctc --timesteps 256 --n-envs 1 --eval-freq 100000 --eval-scenarios 1
       --no-initial-eval --no-progress
       --env-kwargs 'trajectory={motion_time: 0.3, dwell_start: 0.05, dwell_end: 0.05}')
"$PY" train.py --seeds 0 1 --executor local "${sweep[@]}" --out "$work/sweep_local" > /dev/null
"$PY" train.py --seeds 0 1 --executor ray "${sweep[@]}" --out "$work/sweep_ray"
"$PY" -m baselines.rl.sweep "$work/sweep_local" "$work/sweep_ray"

echo "-- benchmarks/bench_scale.py --quick on the cluster (suite part)"
"$PY" benchmarks/bench_scale.py --quick --no-rl
echo "-- scale-out step done in ${SECONDS} s"
