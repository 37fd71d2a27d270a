#!/usr/bin/env bash
# Builds and tests the bindings on a fresh machine that has the Rust toolchain,
# Python 3.9+ with venv and pip, and a C/C++ compiler:
#
#   1. a virtual environment under the cargo target dir (not in the repository) with
#      maturin, pytest, numpy and nibabel from PyPI;
#   2. the mdwt command and the C library (release), the Python package (`pip install
#      ./python`, built by maturin into the same target dir);
#   3. python/: rustfmt and clippy, pytest (which compares against the mdwt command bit
#      for bit), and the brain example;
#   4. crates/capi: its cargo tests (the checked-in header is what cbindgen generates, the
#      ABI as a C host calls it), then examples/c/render.c compiled against libmdwt.so and
#      run, its pixels compared with `mdwt render` at the same seed, and the C++ smoke
#      test compiled against libmdwt.a and run.
#
# Non-interactive and idempotent; a second run reuses the venv and cargo's builds.
# Set CARGO_TARGET_DIR to share a target dir, PYTHON to choose the interpreter.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$ROOT/target}"
OUT="$CARGO_TARGET_DIR/bindings"
VENV="$OUT/venv"
PYTHON="${PYTHON:-python3}"
STEP="start"

step() {
    STEP="$*"
    echo "== $STEP"
}
trap 'echo "error: test_bindings.sh failed during: $STEP" >&2' ERR

for tool in cargo "$PYTHON" cc c++ cmp; do
    command -v "$tool" >/dev/null 2>&1 || { echo "error: $tool not found" >&2; exit 1; }
done
"$PYTHON" -c 'import sys; sys.exit(sys.version_info < (3, 9))' \
    || { echo "error: $PYTHON is older than 3.9" >&2; exit 1; }
mkdir -p "$OUT"

step "virtual environment $VENV"
[ -x "$VENV/bin/python" ] || "$PYTHON" -m venv "$VENV"
PIP=("$VENV/bin/python" -m pip --disable-pip-version-check --quiet)
"${PIP[@]}" install "maturin>=1.9.4,<2" pytest numpy nibabel

step "build the mdwt command and the C library (release)"
cargo build --release --quiet -p mdwt-cli -p mdwt-capi
MDWT="$CARGO_TARGET_DIR/release/mdwt"
LIB="$CARGO_TARGET_DIR/release"

step "build and install the Python package (pip install ./python)"
# maturin is found on PATH by its build backend; without build isolation pip uses the
# venv's maturin and cargo reuses the target dir.
PATH="$VENV/bin:$PATH" "${PIP[@]}" install --no-build-isolation --force-reinstall --no-deps ./python

step "rustfmt and clippy on python/ (not a member of the cargo workspace)"
cargo fmt --manifest-path python/Cargo.toml -- --check
PYO3_PYTHON="$VENV/bin/python" cargo clippy --quiet --manifest-path python/Cargo.toml \
    --all-targets -- -D warnings

step "pytest python/tests"
MDWT_CLI="$MDWT" "$VENV/bin/python" -m pytest python/tests -q -p no:cacheprovider

step "python/examples/brain.py (nibabel brain and a 4-channel array side by side)"
(cd "$OUT" && "$VENV/bin/python" "$ROOT/python/examples/brain.py" "$OUT/brain_and_synthetic.png")

step "cargo test -p mdwt-capi (header is current; the ABI as a C host calls it)"
cargo test --quiet -p mdwt-capi

step "compile examples/c/render.c against libmdwt.so and smoke.cpp against libmdwt.a"
cc -std=c99 -O2 -Wall -Wextra -Werror -I crates/capi/include examples/c/render.c \
    -L"$LIB" -lmdwt -Wl,-rpath,"$LIB" -o "$OUT/render"
c++ -std=c++11 -O2 -Wall -Wextra -Werror -I crates/capi/include examples/c/smoke.cpp \
    "$LIB/libmdwt.a" -lpthread -ldl -lm -o "$OUT/smoke"

step "run the C++ smoke test"
"$OUT/smoke"

step "run the C example and compare its pixels with mdwt render at the same seed"
rm -f "$OUT"/c_*.f32 "$OUT"/c_*.exr "$OUT"/cli_*.exr
"$OUT/render" tests/data/formats/brain/t1.nii.gz examples/brain/t1_99x117x95_uint8.raw \
    examples/brain/t1.json "$OUT"
"$MDWT" render tests/data/formats/brain/t1.nii.gz --width 64 --spp 8 --seed 7 \
    -o "$OUT/cli_path.exr" --quiet
"$MDWT" render --raw examples/brain/t1_99x117x95_uint8.raw --spacing 2,2,2 \
    --tf examples/brain/t1.json --camera -260,300,230,99,117,95,0,0,1,30 \
    --width 64 --spp 8 --seed 7 -o "$OUT/cli_buffer.exr" --quiet
cmp "$OUT/c_path.exr" "$OUT/cli_path.exr"
"$VENV/bin/python" - "$OUT" <<'EOF'
import pathlib, sys
import numpy as np
import mdwt
out = pathlib.Path(sys.argv[1])
for mine, theirs in [("c_path.f32", "cli_path.exr"), ("c_buffer.f32", "cli_buffer.exr")]:
    c = np.fromfile(out / mine, np.float32)
    cli = mdwt.read_exr(out / theirs)
    if c.size != cli.size or c.tobytes() != cli.tobytes():
        diff = np.abs(c - cli.ravel()).max() if c.size == cli.size else "sizes differ"
        sys.exit(f"error: {mine} differs from {theirs} (max |diff| {diff})")
    print(f"{mine}: {cli.shape[1]}x{cli.shape[0]}, identical to mdwt render's {theirs}")
EOF

echo "bindings: all checks passed"
