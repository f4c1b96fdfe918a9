#!/usr/bin/env bash
# The training soak (docs/BENCHMARKS.md, "Soak"): one `dqgat train` run of the default config for an hour,
# sampled every minute for the trainer's resident memory and open file descriptors and for the processes
# it owns (`sumo` children, env workers). Not part of CI.
#
#   benches/soak.sh [OUT_DIR] [SECONDS]          (default: runs/soak, 3600; DQGAT_BIN=path to run another binary)
#
# The replay's capacity is cut to 10K transitions so that it is full within the first ten minutes: after that
# a flat RSS means no leak, while at the default 500K the replay legitimately grows the process for ~90 min.
# The learner runs in fp32 and without the demonstration phase: on a CPU without AVX-512-BF16 the default's
# bf16 pre-training alone takes a large part of the hour, with the actors idle.
# Writes OUT_DIR/soak.csv (minute, rss_mb, fds, threads, sumo, workers, env_steps) beside the run's own logs.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-runs/soak}
secs=${2:-3600}
bin=${DQGAT_BIN:-target/release/dqgat}   # a copy, to rebuild while it runs
[ -x "$bin" ] || { echo "soak: $bin is missing; run cargo build --release first" >&2; exit 2; }
rm -rf "$out" && mkdir -p "$out"
sed -e 's/^capacity = .*/capacity = 10000/' -e 's/^bf16 = .*/bf16 = false/' -e 's/^episodes_per_actor = .*/episodes_per_actor = 0/' \
    configs/cpu.toml >"$out/soak.toml"
"$bin" train --config "$out/soak.toml" --out "$out/run" --wall-s "$secs" --quiet >"$out/train.log" 2>&1 &
pid=$!
trap 'kill "$pid" 2>/dev/null || true' EXIT

descendants() { # every process below $1
    local kids
    kids=$(pgrep -P "$1" || true)
    for k in $kids; do echo "$k"; descendants "$k"; done
}
count_named() { # how many of the pids on stdin run the command $1
    local n=0 p
    while read -r p; do [ "$(cat "/proc/$p/comm" 2>/dev/null)" = "$1" ] && n=$((n + 1)); done
    echo "$n"
}
last_env_steps() {
    tail -n 1 "$out/run/scalars.csv" 2>/dev/null | awk -F, '{ s = $1 } END { print s + 0 }'
}

echo "minute,rss_mb,fds,threads,sumo,workers,env_steps" >"$out/soak.csv"
minute=0
start=$(date +%s)
while kill -0 "$pid" 2>/dev/null; do
    rss_kb=$(awk '/^VmRSS/ { print $2 }' "/proc/$pid/status" 2>/dev/null || echo 0)
    threads=$(awk '/^Threads/ { print $2 }' "/proc/$pid/status" 2>/dev/null || echo 0)
    fds=$(ls "/proc/$pid/fd" 2>/dev/null | wc -l)
    tree=$(descendants "$pid")
    sumo=$(echo "$tree" | count_named sumo)
    workers=$(echo "$tree" | count_named dqgat)
    echo "$minute,$((rss_kb / 1024)),$fds,$threads,$sumo,$workers,$(last_env_steps)" >>"$out/soak.csv"
    minute=$((minute + 1))
    while [ $(( $(date +%s) - start )) -lt $((minute * 60)) ] && kill -0 "$pid" 2>/dev/null; do sleep 1; done
done
trap - EXIT
wait "$pid" && rc=0 || rc=$?
echo "soak: train exited $rc after $minute minutes; samples in $out/soak.csv" >&2
exit "$rc"
