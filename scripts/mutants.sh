#!/usr/bin/env bash
# Mutation testing of the Rust core with cargo-mutants (issue 14). Not part of .ci/run: the
# full set is ~5300 mutants at one rebuild and one `cargo test -p planarpose` each (days of
# CPU), so a run is usually a deterministic sample.
#
#   scripts/mutants.sh                         # every mutant of the files in .cargo/mutants.toml
#   scripts/mutants.sh --shard 0/100           # the 1-in-100 sample: mutants i with i % 100 == 0
#   scripts/mutants.sh -F 'src/reprojection'   # only mutants whose name matches (one file)
#   JOBS=1 OUT=/tmp/m scripts/mutants.sh ...   # parallel trees (default 2), output directory
#   scripts/mutants.sh --summary [OUT]         # per-file table of the last run
#   WITHOUT_TESTS="values accuracy_bounds" ... # drop these tests/*.rs from the copies (a
#                                              # "before" score without some test files)
#
# Other arguments go to cargo-mutants. The configuration — files, profile, timeouts, the
# equivalent mutants and why each is — is .cargo/mutants.toml. Each job works --in-place in its
# own copy of the tree made with the built target/mutants and the files' times kept, so only
# the mutated crate rebuilds (cargo-mutants' own copies reset the times, which makes every
# dependency rebuild in every copy). The sample of --shard k/n does not depend on JOBS: job j
# runs round-robin shard k + n·j of n·JOBS. Results: OUT/{caught,missed,timeout,unviable}.txt
# merged from OUT/job*/mutants.out. Needs cargo-mutants (`cargo install cargo-mutants`).
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
out=${OUT:-$root/mutants.out}

summary() {
    local dir=$1
    for kind in caught missed timeout unviable; do
        sed -E "s/^([^:]+):.*/\1 $kind/" "$dir/$kind.txt" 2>/dev/null || true
    done | sort | uniq -c | awk '
        { n[$2 " " $3] = $1; files[$2] = 1 }
        END {
            for (f in files) {
                c = n[f " caught"] + 0; m = n[f " missed"] + 0; t = n[f " timeout"] + 0; u = n[f " unviable"] + 0
                v = c + m + t
                printf "| %s | %d | %d | %d | %d | %s |\n", f, c, m, t, u, v ? sprintf("%.0f %%", 100 * (c + t) / v) : "-"
                C += c; M += m; T += t; U += u
            }
            V = C + M + T
            printf "| ~total | %d | %d | %d | %d | %s |\n", C, M, T, U, V ? sprintf("%.0f %%", 100 * (C + T) / V) : "-"
        }' | sort | sed '1i | file | caught | missed | timeout | unviable | caught of viable |\n|---|---:|---:|---:|---:|---:|' | sed 's/| ~total/| total/'
}

if [[ "${1:-}" == "--summary" ]]; then
    summary "${2:-$out}"
    exit 0
fi

command -v cargo-mutants >/dev/null || { echo "cargo-mutants not found: cargo install cargo-mutants" >&2; exit 2; }

# --shard k/n is ours (split over the jobs); everything else goes to cargo-mutants.
k=0 n=1 args=()
while (($#)); do
    case $1 in
        --shard) IFS=/ read -r k n <<<"$2"; shift 2 ;;
        --shard=*) IFS=/ read -r k n <<<"${1#--shard=}"; shift ;;
        *) args+=("$1"); shift ;;
    esac
done
jobs=${JOBS:-2}

# The unmutated tree, built once; every copy starts from it.
nice cargo test -p planarpose --profile mutants --no-run -q
mkdir -p "$out"
rm -f "$out"/{caught,missed,timeout,unviable}.txt
pids=() trees=()
for ((j = 0; j < jobs; j++)); do
    tree=$(mktemp -d /tmp/planarpose-mutants.XXXXXX)
    trees+=("$tree")
    tar -C "$root" --exclude=./target/release --exclude=./target/debug --exclude=./.venv \
        --exclude=./mutants.out --exclude=./.git -cf - . | tar -C "$tree" -xf -
    for t in ${WITHOUT_TESTS:-}; do rm "$tree/crates/planarpose/tests/$t.rs"; done
    (cd "$tree" && nice cargo mutants -p planarpose --in-place --baseline skip \
        --timeout "${TIMEOUT:-300}" --sharding round-robin \
        --shard "$((k + n * j))/$((n * jobs))" -o "$out/job$j" "${args[@]}" \
        >"$out/job$j.log" 2>&1) &
    pids+=($!)
done
status=0
for p in "${pids[@]}"; do wait "$p" || status=$?; done
rm -rf "${trees[@]}"
for kind in caught missed timeout unviable; do
    cat "$out"/job*/mutants.out/$kind.txt 2>/dev/null | sort >"$out/$kind.txt" || true
done
summary "$out"
# cargo-mutants exits 2 when mutants were missed, 3 on timeouts: not an error of this script.
((status <= 3)) || exit "$status"
