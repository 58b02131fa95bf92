"""handme.RetrieveEnv: the gymnasium API, determinism, masks, errors, and records equal to
the benchmark's."""

import numpy as np
import pytest

import gymnasium as gym
from gymnasium.utils.env_checker import check_env

import handme
import python_policy
from conftest import HIDDEN, SMALL, records


def test_check_env_passes():
    env = gym.make(handme.ENV_ID, scenes=[str(SMALL)], episodes=2)
    try:
        check_env(env.unwrapped)
    finally:
        env.close()


def test_reset_with_one_seed_twice_gives_identical_observations(tmp_path):
    env = handme.RetrieveEnv(scenes=[SMALL], episodes=2, frames=True, out=tmp_path)
    try:
        obs_a, info_a = env.reset(seed=11)
        env.reset()  # another episode in between
        obs_b, info_b = env.reset(seed=11)
    finally:
        env.close()
    assert info_a == info_b
    assert obs_a.keys() == obs_b.keys() == {"command", "crops", "mask", "rgb", "depth", "ids"}
    assert obs_a["command"] == obs_b["command"]
    for key in ("crops", "mask", "rgb", "depth", "ids"):
        assert obs_a[key].dtype == obs_b[key].dtype
        assert np.array_equal(obs_a[key], obs_b[key]), key
    # Real content: visible candidates have non-empty crops, the frame sees the objects.
    visible = np.flatnonzero(obs_a["mask"])
    assert len(visible) >= 1
    assert all(obs_a["crops"][k].any() for k in visible)
    assert obs_a["crops"].shape == (3, 64, 64, 3)
    assert set(np.unique(obs_a["ids"])) >= {16 + int(k) for k in visible}
    assert obs_a["depth"].max() > 0.5


def test_a_step_on_a_masked_out_candidate_is_a_clear_error(tmp_path):
    # The camera of hidden_target sees the scissors (slot 0), not the mug (slot 1).
    env = handme.RetrieveEnv(scenes=[HIDDEN], episodes=1, answers="any", out=tmp_path)
    try:
        obs, _ = env.reset(seed=0)
        assert obs["mask"].tolist() == [1, 0]
        with pytest.raises(ValueError, match=r"action 1: that candidate is masked out"):
            env.step(1)
        with pytest.raises(ValueError, match=r"expected a candidate slot in \[0, 2\)"):
            env.step(5)
        # The episode still waits for a valid choice.
        _, reward, terminated, truncated, info = env.step(0)
        assert terminated and not truncated
        assert info["record"]["chosen"].startswith("scissors")
        assert reward == (1.0 if info["end_to_end_success"] else 0.0)
        with pytest.raises(RuntimeError, match="before reset"):
            env.step(0)
    finally:
        env.close()


def test_a_bad_scene_raises_naming_file_and_line(tmp_path):
    text = SMALL.read_text().replace("fov_y_deg = 60.0", 'fov_y_deg = "wide"')
    line = next(i for i, l in enumerate(text.splitlines(), 1) if l.startswith("fov_y_deg"))
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace('"../../../robots', f'"{SMALL.parent}/../../../robots'))
    with pytest.raises(handme.InputError, match=rf"bad\.toml:{line}:\d+"):
        handme.RetrieveEnv(scenes=[bad], out=tmp_path / "out")
    missing = tmp_path / "nowhere.toml"
    with pytest.raises(handme.InputError, match=r"nowhere\.toml: no such scene file"):
        handme.RetrieveEnv(scenes=[missing], out=tmp_path / "out")


def test_env_records_equal_the_benchmarks(tmp_path):
    episodes, seed = 3, 5

    def colourful(obs):
        return [python_policy.colourful_fraction(c) for c in obs["crops"]]

    handme.bench([SMALL], retriever=colourful, episodes=episodes, seed=seed, jobs=1,
                 out=tmp_path / "bench")
    expected = records(tmp_path / "bench")

    env = handme.RetrieveEnv(scenes=[SMALL], episodes=episodes, out=tmp_path / "env")
    got, rewards = [], []
    try:
        obs, _ = env.reset(seed=seed)
        for k in range(episodes):
            if k:
                obs, _ = env.reset()
            # A score per slot (masked-out ones are ignored): the callable's scores.
            scores = np.array([python_policy.colourful_fraction(c) for c in obs["crops"]])
            _, reward, _, _, info = env.step(scores)
            rec = dict(info["record"])
            rec.pop("retriever")
            got.append(rec)
            rewards.append(reward)
    finally:
        env.close()
    assert len(expected) == episodes
    assert got == expected
    assert rewards == [1.0 if r["end_to_end_success"] else 0.0 for r in expected]
