#!/usr/bin/env bash
# Runs every fuzz target of fuzz/ (or the ones named) for SECONDS each (default 600)
# with libFuzzer through `cargo fuzz`, then prints one summary line per target:
# executions, time, coverage (libFuzzer's `cov` edges and `ft` features), corpus size,
# peak memory and findings. See TESTING.md.
#
#   scripts/fuzz.sh [SECONDS] [TARGET...]
#
# Environment:
#   FUZZ_JOBS=N         targets run N at a time (default 1; the machine is shared)
#   FUZZ_MAX_LEN=BYTES  largest input libFuzzer makes (default 8192)
#   FUZZ_SANITIZER=S    address (default) or none (faster, catches less)
#   CARGO_TARGET_DIR    build directory (default fuzz/target)
#
# Inputs that grow coverage go to fuzz/generated/<target>/ (not committed); the seeds
# of fuzz/corpus/<target>/ are read, never written. A crash, hang (-timeout) or
# oversized allocation (-rss_limit_mb, -malloc_limit_mb) is saved as
# fuzz/artifacts/<target>/<kind>-<hash>; reproduce it with
#   cargo fuzz run <target> fuzz/artifacts/<target>/<file>
# The exit status is 1 when any target found something.
set -euo pipefail

secs=${1:-600}
shift || true
repo=$(cd "$(dirname "$0")/.." && pwd)
cd "$repo"

# cargo fuzz passes nightly `-Z` flags (the sanitizer, coverage instrumentation);
# RUSTC_BOOTSTRAP lets the stable toolchain accept them.
export RUSTC_BOOTSTRAP=1
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-$repo/fuzz/target}
sanitizer=${FUZZ_SANITIZER:-address}
jobs=${FUZZ_JOBS:-1}
max_len=${FUZZ_MAX_LEN:-8192}

if ! cargo fuzz --version >/dev/null 2>&1; then
    echo "error: cargo fuzz is not installed (cargo install cargo-fuzz; see TESTING.md)" >&2
    exit 2
fi

if [ $# -gt 0 ]; then
    targets=("$@")
else
    mapfile -t targets < <(cargo fuzz list)
fi

cargo fuzz build --sanitizer "$sanitizer"

gen=$repo/fuzz/generated
# The targets write their fixture files under TMPDIR; keep them out of /tmp's way.
export TMPDIR=$gen/tmp.$$
mkdir -p "$TMPDIR"

run_one() {
    local t=$1
    mkdir -p "$gen/$t" "$repo/fuzz/artifacts/$t"
    local start=$SECONDS status=0
    cargo fuzz run --sanitizer "$sanitizer" "$t" "$gen/$t" "$repo/fuzz/corpus/$t" -- \
        -max_total_time="$secs" -timeout=10 -rss_limit_mb=2048 -malloc_limit_mb=2048 \
        -max_len="$max_len" -print_final_stats=1 >"$gen/$t.log" 2>&1 || status=$?
    echo "$((SECONDS - start)) $status" >"$gen/$t.status"
}

pids=()
for t in "${targets[@]}"; do
    run_one "$t" &
    pids+=($!)
    if [ ${#pids[@]} -ge "$jobs" ]; then
        wait "${pids[0]}"
        pids=("${pids[@]:1}")
    fi
done
wait

found=0
printf '%-12s %12s %7s %7s %7s %7s %8s  %s\n' \
    target executions seconds cov ft corpus rss_mb findings
for t in "${targets[@]}"; do
    log=$gen/$t.log
    read -r took status <"$gen/$t.status"
    execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
    rss=$(sed -n 's/^stat::peak_rss_mb: *//p' "$log" | tail -1)
    last=$(grep -E '^#[0-9]+.*cov: ' "$log" | tail -1 || true)
    cov=$(sed -n 's/.* cov: \([0-9]*\).*/\1/p' <<<"$last")
    ft=$(sed -n 's/.* ft: \([0-9]*\).*/\1/p' <<<"$last")
    corp=$(sed -n 's/.* corp: \([0-9]*\).*/\1/p' <<<"$last")
    findings=$(grep -oE 'Test unit written to [^ ]+' "$log" | sed 's/Test unit written to //' || true)
    if [ "$status" != 0 ] || [ -n "$findings" ]; then
        found=1
        findings=${findings:-"exit status $status, see $log"}
    fi
    printf '%-12s %12s %7s %7s %7s %7s %8s  %s\n' "$t" "${execs:-?}" "$took" "${cov:-?}" \
        "${ft:-?}" "${corp:-?}" "${rss:-?}" "${findings:-none}"
done
rm -rf "$TMPDIR"
exit $found
