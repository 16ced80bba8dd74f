#!/usr/bin/env bash
# Cold and warm wall times of the README's two commands (README, "Build times").
#
#   bash tests/bench/build_times.sh [WORKDIR]
#
# Clones HEAD into WORKDIR (default: a new temporary folder) and runs `make paper` then `make test` twice with
# CI=true and QUADGYM_CACHE in WORKDIR, so the first round starts from an empty cargo target directory and
# virtualenv and the second is warm. Each round gets fresh rerun config and data directories. pip's own
# download cache (~/.cache/pip) is left as it is. Prints one line per command: round, command, exit code, seconds.
set -uo pipefail
work=${1:-$(mktemp -d)}
git clone -q "$(git rev-parse --show-toplevel)" "$work/repo"
cd "$work/repo" || exit 1
export CI=true QUADGYM_CACHE="$work/cache"
for round in cold warm; do
    export XDG_CONFIG_HOME="$work/xdg-$round/config" XDG_DATA_HOME="$work/xdg-$round/data"
    for target in paper test; do
        start=$(date +%s)
        make "$target" > "$work/$round-$target.log" 2>&1
        rc=$?
        echo "$round make $target rc=$rc secs=$(( $(date +%s) - start ))"
    done
done
