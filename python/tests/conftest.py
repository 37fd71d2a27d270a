"""Shared fixtures: the repository's data, and the `mdwt` command to compare against."""

import os
import pathlib
import shutil
import subprocess

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]
BRAIN_NII = REPO / "tests" / "data" / "formats" / "brain" / "t1.nii.gz"
BRAIN_DIR = REPO / "examples" / "brain"
BRAIN_RAW = BRAIN_DIR / "t1_99x117x95_uint8.raw"


def _find_cli():
    given = os.environ.get("MDWT_CLI")
    if given:
        return pathlib.Path(given)
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    for profile in ("release", "debug"):
        p = target / profile / "mdwt"
        if p.exists():
            return p
    found = shutil.which("mdwt")
    return pathlib.Path(found) if found else None


@pytest.fixture(scope="session")
def cli():
    """Runs `mdwt ARGS...`; the binary is $MDWT_CLI (scripts/test_bindings.sh sets it) or
    the one cargo built."""
    path = _find_cli()
    if path is None or not path.exists():
        pytest.fail("the mdwt command is needed: build it (cargo build --release -p mdwt-cli) "
                    "and set MDWT_CLI to its path")

    def run(*args, cwd=None):
        done = subprocess.run([str(path), *map(str, args)], capture_output=True, text=True,
                              cwd=cwd, timeout=300)
        assert done.returncode == 0, f"mdwt {' '.join(map(str, args))}: {done.stderr}"
        return done

    return run
