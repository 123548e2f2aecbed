#!/usr/bin/env bash
# The suite under load, as issue 19 checks it (README "Tests"): rounds of two fresh clones
# of this repository's HEAD, each running `CI=true bash .ci/run` beside the other, so that
# each is the other's load. Both are started as a shell's background jobs (SIGINT ignored,
# as a CI runner may start them). Stops after the first round with a failure.
#
#   tools/loaded_ci.sh [ROUNDS] [WORKDIR]     (default: 3 rounds in /tmp/eyerobot-loaded)
#
# WORKDIR/rounds.log: each side's exit code, wall time and clock time; WORKDIR/ci_<round>
# <side>.log: its whole output; WORKDIR/load.log: the load average every 30 s.
set -uo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
rounds=${1:-3}
work=${2:-/tmp/eyerobot-loaded}
mkdir -p "$work"
(while true; do echo "$(date +%T) $(cut -d' ' -f1-3 /proc/loadavg)"; sleep 30; done) \
    >> "$work/load.log" &
loader=$!
trap 'kill $loader 2>/dev/null' EXIT
for round in $(seq "$rounds"); do
    pids=()
    for side in a b; do
        rm -rf "$work/clone_$round$side"
        git clone -q "$repo" "$work/clone_$round$side"
    done
    commit=$(git -C "$work/clone_${round}a" rev-parse --short HEAD)  # HEAD may move on
    echo "round $round start $(date +%T) at $commit" >> "$work/rounds.log"
    for side in a b; do
        (cd "$work/clone_$round$side" && start=$SECONDS
         CI=true bash .ci/run > "$work/ci_$round$side.log" 2>&1
         echo "round $round side $side exit $? after $((SECONDS - start)) s, $(date +%T)" \
             >> "$work/rounds.log") &
        pids+=($!)
    done
    wait "${pids[@]}"
    if grep -q "round $round side . exit [1-9]" "$work/rounds.log"; then
        echo "stopped after round $round" >> "$work/rounds.log"
        break
    fi
done
cat "$work/rounds.log"
