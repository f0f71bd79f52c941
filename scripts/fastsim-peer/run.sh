#!/usr/bin/env bash
# FASTSim 3.1.0 as the peer (issue 30): a venv with fastsim==3.1.0 from PyPI
# (target/fastsim-venv), FASTSim run on both bundled files over UDDS, HWFET,
# US06, WLTC 3b, Artemis urban and NEDC, cold and hot
# (target/fastsim-peer/fastsim-runs.csv and the Sonata's engine histories),
# then the Rust test that replays those histories through emsbench's engine
# thermal model, and the Sonata battery thermal model's share (battery_thermal.py).
# Needs Python >= 3.10 with venv and pip, and PyPI.
set -euo pipefail
cd "$(dirname "$0")/../.."
cargo build --release --bin emsbench
venv=target/fastsim-venv
if [ ! -x "$venv/bin/python" ] || ! "$venv/bin/python" -c 'import fastsim' 2>/dev/null; then
    rm -rf "$venv"
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet "fastsim==3.1.0"
fi
out=target/fastsim-peer
rm -rf "$out"
"$venv/bin/python" -W ignore::DeprecationWarning scripts/fastsim-peer/run_fastsim.py \
    "$PWD/target/release/emsbench" "$out" > "$out.log"
# The Sonata's battery thermal model (not imported) measured in FASTSim itself:
# its runs again with the battery's temperature held at the start.
"$venv/bin/python" -W ignore::DeprecationWarning scripts/fastsim-peer/battery_thermal.py \
    "$PWD/target/release/emsbench" | tee "$out/battery-thermal.md"
EMSBENCH_FASTSIM_PEER="$PWD/$out" cargo test --release --test fastsim_peer -- --nocapture
