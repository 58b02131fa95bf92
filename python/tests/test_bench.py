"""handme.bench: a Python callable as the retriever gives the same records as the JSON-lines
policy doing the same thing, and the run folder the CLI writes."""

import json
import sys

import pytest

import handme
import python_policy
from conftest import ROOT, SMALL, records


def test_a_python_callable_gives_the_records_of_the_json_lines_policy(tmp_path):
    args = dict(episodes=3, seed=5)
    calls = []

    def policy(obs):
        calls.append(obs["episode_id"])
        assert obs["crops"].shape[1:] == (64, 64, 3) and obs["crops"].dtype.name == "uint8"
        assert len(obs["ids"]) == len(obs["crops"]) == len(obs["occluded_fraction"])
        return python_policy.scores(obs)

    summary = handme.bench([SMALL], retriever=policy, jobs=2, out=tmp_path / "py", **args)
    external = f"external:{sys.executable} {ROOT / 'examples/policy.py'}"
    handme.bench([SMALL], retriever=external, jobs=1, out=tmp_path / "ext", **args)

    py, ext = records(tmp_path / "py"), records(tmp_path / "ext")
    assert len(py) == 3 and sorted(calls) == [r["episode_id"] for r in py]
    assert py == ext
    assert all(c["score"] is not None for r in py for c in r["candidates"] if c["visible"])
    # The summary returned is summary.json, and the folder is the CLI's.
    on_disk = json.loads((tmp_path / "py/summary.json").read_text())
    assert summary == on_disk
    assert summary["episodes"] == 3
    for f in ("run.json", "summary.md", "report.html"):
        assert (tmp_path / "py" / f).is_file(), f
    assert summary["retriever"].startswith("python:")


def test_a_raising_callable_fails_its_episodes_as_policy_errors(tmp_path):
    def broken(obs):
        raise RuntimeError("no idea")

    handme.bench([SMALL], retriever=broken, episodes=1, seed=5, out=tmp_path)
    (rec,) = records(tmp_path)
    assert rec["failure"] == "policy_error"
    assert "no idea" in rec["failure_detail"]


def test_bad_arguments_raise_input_errors(tmp_path):
    with pytest.raises(handme.InputError, match="one of embedding, random, oracle"):
        handme.bench([SMALL], retriever="psychic", out=tmp_path)
    with pytest.raises(handme.InputError, match="episodes=0"):
        handme.bench([SMALL], retriever="random", episodes=0, out=tmp_path)
    with pytest.raises(TypeError, match="expected a built-in name"):
        handme.bench([SMALL], retriever=42, out=tmp_path)
