#!/usr/bin/env bash
# Mutation testing of the Rust core with cargo-mutants (issue 14). Not part of .ci/run: the
# full set is ~9000 mutants at one rebuild and one `cargo test -p planarpose` each.
#
#   scripts/mutants.sh                     # every mutant of the files in .cargo/mutants.toml
#   scripts/mutants.sh --shard 0/150       # a deterministic 1-in-150 sample (round robin)
#   scripts/mutants.sh -f crates/planarpose/src/reprojection.rs   # one file
#   JOBS=1 scripts/mutants.sh ...          # parallel scratch trees (default 2)
#
# Extra arguments go to cargo-mutants. The configuration (files, profile, timeouts, the
# equivalent mutants and why) is .cargo/mutants.toml; results land in mutants.out/ (its
# caught.txt, missed.txt, timeout.txt, unviable.txt, outcomes.json). Summarise a run with
# `scripts/mutants.sh --summary [DIR]`. Needs cargo-mutants (`cargo install cargo-mutants`).
set -euo pipefail
cd "$(dirname "$0")/.."

if [[ "${1:-}" == "--summary" ]]; then
    out="${2:-mutants.out}"
    # Per file: caught / missed / timeout / unviable, and the score over viable mutants.
    for kind in caught missed timeout unviable; do
        sed -E "s/^([^:]+):.*/\1 $kind/" "$out/$kind.txt" 2>/dev/null || true
    done | sort | uniq -c | awk '
        { n[$2][$3] = $1; files[$2] = 1 }
        END {
            printf "%-50s %6s %6s %6s %8s %7s\n", "file", "caught", "missed", "timeout", "unviable", "score"
            for (f in files) {
                c = n[f]["caught"] + 0; m = n[f]["missed"] + 0; t = n[f]["timeout"] + 0; u = n[f]["unviable"] + 0
                v = c + m + t
                printf "%-50s %6d %6d %6d %8d %6s\n", f, c, m, t, u, v ? sprintf("%.0f%%", 100 * (c + t) / v) : "-"
                C += c; M += m; T += t; U += u
            }
            V = C + M + T
            printf "%-50s %6d %6d %6d %8d %6s\n", "total", C, M, T, U, V ? sprintf("%.0f%%", 100 * (C + T) / V) : "-"
        }' | sort
    exit 0
fi

command -v cargo-mutants >/dev/null || { echo "cargo-mutants not found: cargo install cargo-mutants" >&2; exit 2; }
# Build the unmutated tree once (target/mutants), so that every scratch copy starts from it.
nice cargo test -p planarpose --profile mutants --no-run -q
exec nice cargo mutants -p planarpose --jobs "${JOBS:-2}" --sharding round-robin --baseline skip "$@"
