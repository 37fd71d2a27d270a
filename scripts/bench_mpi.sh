#!/usr/bin/env bash
# The figures of BENCHMARKS.md "Scale-out with MPI": time per pass and bytes
# communicated per pass for P = 1, 2, 4 ranks in both --distribute modes, and each
# rank's peak memory, from the ranks' own --stats.
#
#   bash scripts/bench_mpi.sh DIR [WIDTH HEIGHT SPP THREADS]
#
# DIR holds raw channels <name>_<X>x<Y>x<Z>_<type>.raw with a TF <name>.json each
# (scripts/make_nyx_volume.py of the perf branch writes such a directory). Needs an
# `mdwt` built with `cargo build --release -p mdwt-cli --features mpi` (MDWT to
# override) and OpenMPI's mpirun.
set -euo pipefail
dir=${1:?usage: bench_mpi.sh DIR [WIDTH HEIGHT SPP THREADS]}
width=${2:-512}
height=${3:-512}
spp=${4:-8}
threads=${5:-1}
root="$(cd "$(dirname "$0")/.." && pwd)"
mdwt=${MDWT:-${CARGO_TARGET_DIR:-$root/target}/release/mdwt}
out=${OUT:-$root/target/bench-mpi}
mkdir -p "$out"

args=()
for name in density temperature vx metals; do
    f=$(ls "$dir"/"$name"_*.raw 2>/dev/null | head -n 1 || true)
    [[ -n $f ]] || continue
    args+=(--raw "$f")
    [[ -f $dir/$name.json ]] && args+=(--tf "$dir/$name.json")
done
if ((${#args[@]} == 0)); then
    for f in "$dir"/*.raw; do args+=(--raw "$f"); done
fi

for mode in samples bricks; do
    for p in 1 2 4; do
        echo "== $mode, $p rank(s)" >&2
        mpirun --allow-run-as-root --oversubscribe --bind-to none -np "$p" \
            "$mdwt" render "${args[@]}" --distribute "$mode" \
            --width "$width" --height "$height" --spp "$spp" --threads "$threads" \
            --light -0.4,-1,-0.3,2 --seed 1 --quiet \
            -o "$out/$mode-$p.exr" --stats "$out/$mode-$p.json"
    done
done

python3 - "$out" <<'EOF'
import json, sys
out = sys.argv[1]
print("| mode | P | s / spp (wall) | CPU s / spp (sum of ranks) | s / pass (wall) | s / pass in reductions (max rank) | bytes / pass / rank | final reduction (bytes / rank, s) | setup s (load + scan + bricks) | peak RSS per rank (max) | voxels held per rank (max) |")
print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
for mode in ("samples", "bricks"):
    for p in (1, 2, 4):
        s = json.load(open(f"{out}/{mode}-{p}.json"))
        r = s["per_rank"]
        passes = max(s["passes"], 1)
        comm = max(x["pass_comm_seconds"] for x in r) / passes
        rss = max(x["peak_rss_bytes"] for x in r) / 2**20
        held = max(x["voxels_held"] for x in r)
        total = s.get("volume_voxels") or max(x["voxels_held"] for x in r)
        load = max(x["load_seconds"] + x["build_seconds"] for x in r)
        per_spp = s["wall_render_seconds"] / max(s["spp"], 1)
        cpu = sum(x["pass_cpu_seconds"] for x in r) / max(s["spp"], 1)
        print(f"| {mode} | {p} | {per_spp:.3f} | {cpu:.3f} | {s['seconds_per_pass']:.3f} | {comm:.3f} | "
              f"{s['bytes_per_pass_per_rank']:,} | {s['final_reduce_bytes_per_rank']:,}, "
              f"{s['final_reduce_seconds']:.3f} | {load:.1f} | {rss:.0f} MiB | "
              f"{held:,} ({100 * held / total:.1f}%) |")
EOF
