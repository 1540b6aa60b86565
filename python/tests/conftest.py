"""Fixtures of engram's Python tests: the engram binary and a session it records.

`cargo test --workspace` runs these through tests/python.rs, which sets ENGRAM_BIN to the
binary it built. Run alone: `ENGRAM_BIN=target/debug/engram .venv/bin/python -m pytest python/tests`.
"""

import json
import os
import shutil
import subprocess

import pytest


def _require(what: str) -> None:
    """Skips, or fails under ENGRAM_REQUIRE_ALL=1 (CI: every check must run)."""
    if os.environ.get("ENGRAM_REQUIRE_ALL") == "1":
        pytest.fail(f"{what} [ENGRAM_REQUIRE_ALL=1: every check must run]")
    pytest.skip(what)


@pytest.fixture(scope="session")
def engram_bin() -> str:
    path = os.environ.get("ENGRAM_BIN") or shutil.which("engram")
    if not path:
        _require("no engram binary (set ENGRAM_BIN, or run through `cargo test`)")
    return path


def run(engram_bin: str, *args: str, ok=(0,)) -> subprocess.CompletedProcess:
    p = subprocess.run([engram_bin, *args], capture_output=True, text=True, timeout=600)
    assert p.returncode in ok, f"engram {' '.join(args)}: exit {p.returncode}\n{p.stdout}\n{p.stderr}"
    return p


@pytest.fixture(scope="session")
def session_file(engram_bin, tmp_path_factory) -> str:
    """12 exploration episodes of the T-maze, recorded by the live pipeline."""
    out = tmp_path_factory.mktemp("session") / "S.mcap"
    run(
        engram_bin,
        "run",
        "sim-tmaze",
        "--episodes",
        "12",
        "--record",
        str(out),
        "--set",
        f"pipeline.name=py{os.getpid()}",
    )
    return str(out)


@pytest.fixture(scope="session")
def inspected(engram_bin, session_file) -> dict:
    return json.loads(run(engram_bin, "inspect", session_file, "--json").stdout)
