"""Shared helpers of the vsim pytest suite: the repository's scenes and the `vsim` CLI."""

import os
import pathlib
import shutil
import subprocess

import pytest

REPO = pathlib.Path(__file__).resolve().parents[3]
SCENES = REPO / "scenes"


def cli_path():
    """The `vsim` binary: $VSIM_CLI, else target/release/vsim or target/debug/vsim, else PATH."""
    given = os.environ.get("VSIM_CLI")
    if given:
        return pathlib.Path(given)
    for profile in ("release", "debug"):
        p = REPO / "target" / profile / "vsim"
        if p.exists():
            return p
    found = shutil.which("vsim")
    return pathlib.Path(found) if found else None


@pytest.fixture
def vsim_cli():
    """Runs the CLI: `vsim_cli(*args)` -> CompletedProcess. Skipped without a binary unless
    VSIM_REQUIRE_CLI=1 (CI), where a missing binary fails."""
    path = cli_path()
    if path is None or not path.exists():
        if os.environ.get("VSIM_REQUIRE_CLI") == "1":
            pytest.fail("VSIM_REQUIRE_CLI=1 but no vsim binary (set VSIM_CLI)")
        pytest.skip("no vsim binary (build it with cargo build --release -p vsim-cli)")

    def run(*args):
        return subprocess.run(
            [str(path), *map(str, args)], capture_output=True, text=True, cwd=REPO
        )

    return run
