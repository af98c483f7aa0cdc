#!/usr/bin/env bash
# Two checkouts side by side in one run: bench/backends_bench.py in each, alternating, ROUNDS times.
#
#     bench/worktrees_ab.sh AFTER_DIR BEFORE_DIR [backends_bench.py args...]
#     e.g. bench/worktrees_ab.sh ../ephem-new ../ephem-base --iterations 2000 --processes 1
#
# Each directory is a bootstrapped worktree (its own .venv, build and install). Every line says which
# commit ran and the load average at its start: a change's effect is read from neighbouring rounds,
# since the machine's load moves the absolute figures (docs/performance.md).
set -euo pipefail
after="$1" before="$2"
shift 2
for round in $(seq "${ROUNDS:-2}"); do
  for dir in "$after" "$before"; do
    echo "== round $round: $(basename "$dir") $(git -C "$dir" log --oneline -1 | cut -c1-8), $(uptime | sed 's/.*load/load/')"
    (cd "$dir" && scripts/run python bench/backends_bench.py "$@" 2>&1 | tail -2)
  done
done
echo "== end, $(uptime | sed 's/.*load/load/')"
