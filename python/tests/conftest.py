"""Shared fixtures: the repository's scenarios and the Rust binaries to compare with."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"
SMALL_BOX = SCENARIOS / "single_arm_small_box.ron"
LARGE_BOX = SCENARIOS / "dual_arm_large_box.ron"


def rust_binary(name: str, example: bool = False) -> Path | None:
    """A Rust binary of this checkout: `$WHOLEARM_BIN_DIR`, else target/{release,debug}."""
    dirs = [Path(os.environ["WHOLEARM_BIN_DIR"])] if "WHOLEARM_BIN_DIR" in os.environ else []
    dirs += [ROOT / "target" / "release", ROOT / "target" / "debug"]
    for d in dirs:
        p = (d / "examples" / name) if example else (d / name)
        if p.is_file() and os.access(p, os.X_OK):
            return p
    return None


def require_binary(name: str, example: bool = False) -> Path:
    """The binary, or a skip (CI builds them: python/ci.sh); `WHOLEARM_REQUIRE_BINS=1`
    turns the skip into a failure."""
    p = rust_binary(name, example)
    if p is None:
        msg = f"{'example ' if example else ''}{name} not built (cargo build{' --example ' + name if example else ''})"
        if os.environ.get("WHOLEARM_REQUIRE_BINS") == "1":
            pytest.fail(msg)
        pytest.skip(msg)
    return p


@pytest.fixture
def small_box() -> Path:
    return SMALL_BOX


@pytest.fixture
def large_box() -> Path:
    return LARGE_BOX


@pytest.fixture
def cli() -> Path:
    return require_binary("wholearm")


@pytest.fixture
def hand_policy_bin() -> Path:
    return require_binary("hand_policy", example=True)


