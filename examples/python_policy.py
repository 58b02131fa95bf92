#!/usr/bin/env python3
"""An example handme policy in Python (numpy only), for the gymnasium environment and for
``handme.bench``: the heuristic of ``examples/policy.py`` (the JSON-lines template) on numpy
arrays, so both give the same scores, bit for bit.

    score = colourful_fraction - 0.1 * occluded_fraction

colourful_fraction: the fraction of the crop's pixels whose channel spread max - min is at
least 48 of 255. Its quality does not matter; it shows the interfaces.

Run a gymnasium loop (``pip install ./python`` first):

    python3 examples/python_policy.py [--episodes 20] [--seed 0] [--random] [SCENE...]

(``--random``: a uniformly random visible object, ``action_space.sample(mask=...)``).

or the benchmark with it: ``handme.bench(scenes, retriever=python_policy.scores)``.
"""

import argparse
import sys
import time

import numpy as np

COLOURFUL_SPREAD = 48
OCCLUSION_PENALTY = 0.1


def colourful_fraction(crop):
    """The fraction of pixels of an S x S x 3 uint8 crop with channel spread >= 48."""
    spread = crop.max(axis=-1).astype(np.int16) - crop.min(axis=-1).astype(np.int16)
    colourful = int(np.count_nonzero(spread >= COLOURFUL_SPREAD))
    pixels = crop.shape[0] * crop.shape[1]
    return colourful / pixels if pixels else 0.0


def scores(obs):
    """``handme.bench``'s retriever: one score per candidate of ``obs``."""
    return [
        colourful_fraction(crop) - OCCLUSION_PENALTY * float(occluded)
        for crop, occluded in zip(obs["crops"], obs["occluded_fraction"])
    ]


def choose(obs):
    """The environment's action: the slot of the most colourful visible crop."""
    best, best_score = None, -np.inf
    for slot in np.flatnonzero(obs["mask"]):
        s = colourful_fraction(obs["crops"][slot])
        if s > best_score:
            best, best_score = int(slot), s
    return best


def main(argv=None):
    import gymnasium as gym

    import handme  # noqa: F401  (registers handme/Retrieve-v0)

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scenes", nargs="*", help="scene files (default: the data folder's)")
    parser.add_argument("--episodes", type=int, default=20, help="episodes to run")
    parser.add_argument("--seed", type=int, default=0, help="run seed")
    parser.add_argument("--random", action="store_true", help="a random visible object")
    args = parser.parse_args(argv)

    env = gym.make(handme.ENV_ID, scenes=args.scenes or None)
    obs, info = env.reset(seed=args.seed)
    env.action_space.seed(args.seed)
    successes = 0
    t0 = time.perf_counter()
    for k in range(args.episodes):
        if k > 0:
            obs, info = env.reset()
        if not obs["mask"].any():  # an episode that ended at setup: any action
            action = 0
        elif args.random:
            action = int(env.action_space.sample(mask=obs["mask"]))
        else:
            action = choose(obs)
        obs, reward, terminated, truncated, info = env.step(action)
        successes += reward == 1.0
        print(
            f"{k + 1:3d} {info['episode_id']:24s} {info['verb']:10s} action {action} "
            f"reward {reward:.0f} {info['failure'] or 'success'}"
        )
    env.close()
    wall = time.perf_counter() - t0
    print(
        f"{args.episodes} episodes: end-to-end success {successes}/{args.episodes} "
        f"({100.0 * successes / args.episodes:.1f}%), {wall:.1f} s"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
