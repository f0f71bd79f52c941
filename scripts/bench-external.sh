#!/bin/sh
# The external-controller protocol's throughput: `emsbench score` with the
# Python ECMS example (examples/ecms_controller.py) on generated cycles, and the
# same ECMS in Rust (ecms-const) for comparison; prints the card's
# overall.steps_per_s (decisions per second per case, the process's start and
# every JSON line included). A benchmark, not a test: the figures depend on the
# machine and its load.
#
#     scripts/bench-external.sh [emsbench binary]
set -eu
bin=${1:-target/release/emsbench}
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
common="--generated-only --generated 4 --minutes 20 --seed 11 --soc-init 0.25"
"$bin" score $common --controller-cmd 'python3 examples/ecms_controller.py --s 2.6' --out "$out/py" >/dev/null
"$bin" score $common --strategy ecms-const --s 2.6 --out "$out/rust" >/dev/null
for k in py rust; do
    python3 -c "import json,sys; c=json.load(open(sys.argv[1])); o=c['overall']; n=sum(x['steps'] for x in c['cycles']); print(f\"{sys.argv[2]:<6} {o['steps_per_s']:>12.0f} steps/s over {n} steps ({o['ok']}/{o['cycles']} cycles)\")" "$out/$k/score.json" "$k"
done
