"""Shared paths and helpers of the Python package's tests."""

import json
import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SMALL = ROOT / "tests/fixtures/bench/small.toml"
HIDDEN = ROOT / "tests/fixtures/bench/hidden_target.toml"
sys.path.insert(0, str(ROOT / "examples"))


def records(run_dir):
    """The records of a run folder, without what varies between runs (timing) or names the
    policy (retriever)."""
    out = []
    with open(os.path.join(run_dir, "results.jsonl")) as f:
        for line in f:
            rec = json.loads(line)
            rec.pop("timing")
            rec.pop("retriever")
            out.append(rec)
    return out


@pytest.fixture
def small_env(tmp_path):
    import handme

    env = handme.RetrieveEnv(scenes=[SMALL], episodes=2, out=tmp_path / "env")
    yield env
    env.close()
