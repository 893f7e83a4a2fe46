"""The package as installed: in .ci/run's wheel environment, the tests run against the wheel
(not the source tree) on a machine with no Rust toolchain on PATH."""

import importlib.metadata
import os
import shutil
from pathlib import Path

import pytest

import tvfill_rs


@pytest.mark.skipif(not os.environ.get("TVFILL_FROM_WHEEL"), reason="runs in .ci/run's wheel environment")
def test_tests_run_against_the_wheel_without_rust():
    source_tree = Path(__file__).resolve().parent.parent / "python"
    assert source_tree not in Path(tvfill_rs.__file__).resolve().parents
    assert "site-packages" in Path(tvfill_rs.__file__).parts
    assert shutil.which("cargo") is None and shutil.which("rustc") is None
    tags = [
        line.split(":", 1)[1].strip()
        for line in importlib.metadata.distribution("tvfill-rs").read_text("WHEEL").splitlines()
        if line.startswith("Tag:")
    ]
    assert tags and all("abi3" in tag and "manylinux" in tag for tag in tags), tags


def test_the_core_is_loaded():
    assert tvfill_rs.spacing([[0.0, 0, 0], [1.0, 0, 0]]) == pytest.approx(1.0)
