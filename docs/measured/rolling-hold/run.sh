#!/bin/sh
# The figures of README.md, from the repository root (LIGGGHTS 3.8 as `liggghts` on PATH
# for the second command; without it, and without CI set, that test prints SKIPPED).
set -e
cargo test --test dem_rolling_hold -- --nocapture --test-threads 1
cargo test --test liggghts_live rolling_hold_incline_matches_native -- --nocapture
