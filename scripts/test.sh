#!/usr/bin/env bash
# The project's one test command: every test suite mdwt has, on a fresh machine.
# Installs what a suite needs and the machine lacks (Debian packages with apt-get,
# Python packages with pip into a virtual environment under target/), and fails on the
# first suite that fails.
#
#   bash scripts/test.sh            # everything
#   MDWT_TEST_ONLY=cargo bash scripts/test.sh   # one suite: cargo, viewer, bindings, mpi
set -euo pipefail
cd "$(dirname "$0")/.."

only=${MDWT_TEST_ONLY:-all}
run() {
    local name=$1
    shift
    if [[ $only != all && $only != "$name" ]]; then
        return 0
    fi
    echo "== test suite: $name"
    local start=$SECONDS
    "$@"
    echo "== $name passed in $((SECONDS - start)) s"
}

# Unit, statistical, closed-form and end-to-end tests of every crate.
run cargo cargo test --workspace

for suite in viewer bindings mpi; do
    script=scripts/test_$suite.sh
    if [[ -f $script ]]; then
        run "$suite" bash "$script"
    fi
done
echo "all test suites passed"
