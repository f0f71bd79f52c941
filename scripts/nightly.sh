#!/usr/bin/env bash
# Nightly performance benchmarks: builds in release, runs the criterion suite,
# records the medians and throughputs in DIR/history.csv and DIR/<date>-<commit>.json,
# draws DIR/trend.png, and fails (exit 3) naming every benchmark more than 10 %
# slower than in the previous run of the same mode on this machine.
#
#   scripts/nightly.sh [--quick] [--out DIR] [--tolerance 0.10]
#
# --quick: short warm-up and measurement (minutes, not tens of minutes); quick
# runs are only compared with quick runs. Default DIR: results/bench.
set -euo pipefail
cd "$(dirname "$0")/.."

quick=0
out=results/bench
tolerance=0.10
usage() { sed -n '2,10p' "$0" | sed 's/^# \{0,1\}//'; }
while [[ $# -gt 0 ]]; do
    case "$1" in
        --quick) quick=1 ;;
        --out) out="${2:?--out needs a directory}"; shift ;;
        --tolerance) tolerance="${2:?--tolerance needs a fraction}"; shift ;;
        -h|--help) usage; exit 0 ;;
        *) echo "nightly.sh: unknown option $1 (see --help)" >&2; exit 2 ;;
    esac
    shift
done

commit=$(git rev-parse --short=12 HEAD 2>/dev/null || echo unknown)
if [[ -n "$(git status --porcelain --untracked-files=no 2>/dev/null)" ]]; then
    commit="${commit}-dirty"
fi
mode=full
criterion_args=()
if [[ $quick == 1 ]]; then
    mode=quick
    criterion_args=(--warm-up-time 0.5 --measurement-time 2)
fi

cargo build --release
since=$(date +%s)
cargo bench --bench model --bench simulate --bench pmp --bench dp --bench run -- ${criterion_args[@]+"${criterion_args[@]}"}
target_dir="${CARGO_TARGET_DIR:-target}"
"$target_dir/release/emsbench" bench-history \
    --criterion "$target_dir/criterion" --since "$since" --out "$out" \
    --commit "$commit" --mode "$mode" --tolerance "$tolerance"
