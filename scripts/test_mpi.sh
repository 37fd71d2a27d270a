#!/usr/bin/env bash
# The MPI suite (SPEC section 9): builds `mdwt` with `--features mpi` and runs the
# end-to-end tests of crates/cli/tests/mpi.rs, which start `mpirun --allow-run-as-root
# --oversubscribe -np 2` and `-np 4` on this machine:
#   - `--distribute samples` gives the single-process image of the same seed, up to the
#     summation order of the per-pixel sums (at most 2 ulps per value);
#   - `--distribute bricks` agrees pixel by pixel with a single-process render within
#     the per-pixel standard errors, shadows through the bricks included;
#   - each of 4 bricks holds about a quarter of the voxels, as measured by the ranks
#     and as `mdwt info --distribute bricks --ranks 4` predicts;
#   - a bad input ends every rank with one `error:` line.
# Installs OpenMPI and libclang (for rsmpi's bindings) with apt-get when missing.
#
#   bash scripts/test_mpi.sh
set -euo pipefail
cd "$(dirname "$0")/.."

need=()
command -v mpirun >/dev/null 2>&1 || need+=(openmpi-bin)
command -v mpicc >/dev/null 2>&1 || need+=(libopenmpi-dev)
# bindgen loads libclang itself (libclang.so or libclang-N.so), not libclang-cpp, which
# other packages bring without it.
have_libclang() {
    local f
    for f in /usr/lib/llvm-*/lib/libclang.so* /usr/lib/llvm-*/lib/libclang-[0-9]*.so* \
        /usr/lib/*-linux-gnu/libclang.so* /usr/lib/*-linux-gnu/libclang-[0-9]*.so*; do
        [[ -e $f ]] && return 0
    done
    return 1
}
have_libclang || need+=(libclang-dev)
if ((${#need[@]})); then
    echo "installing ${need[*]}"
    sudo=""
    [[ $(id -u) -eq 0 ]] || sudo=sudo
    $sudo apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${need[@]}"
fi
mpirun --version | head -n 1

# The feature's code is outside the workspace-wide clippy run of .ci/run: lint it here.
cargo clippy --quiet -p mdwt-cli --features mpi --all-targets -- -D warnings

# The test binary runs the `mdwt` built with the feature (CARGO_BIN_EXE_mdwt), in the
# test profile (optimised) that `cargo test --workspace` already built the rest in.
# One test at a time: the ranks of each `mpirun` share the cores.
cargo test -p mdwt-cli --features mpi --test cli -- mpi:: distribute:: --test-threads 1
