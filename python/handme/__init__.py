"""handme from Python: the benchmark as a gymnasium environment and as a library.

    import gymnasium as gym
    import handme

    env = gym.make("handme/Retrieve-v0", scenes=["scenes/kitchen_counter.toml"])
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(index_of_a_visible_candidate)

    summary = handme.bench(["scenes/kitchen_counter.toml"], retriever=my_scores, episodes=5)

Data (models/, objects/, scenes/, robots/) is looked for in ``HANDME_DATA`` when it is set,
else in the source checkout the package was built from (``built_from()``), else where the
``handme`` binary looks (beside the executable, the current folder). ``data_dir()`` says
which folder is used; nothing is downloaded.
"""

import json
import os
import stat
import tempfile

import numpy as np

from . import _handme
from ._handme import HandmeError, InputError, built_from, version

__all__ = [
    "RetrieveEnv",
    "bench",
    "data_dir",
    "built_from",
    "version",
    "HandmeError",
    "InputError",
    "ENV_ID",
]

DATA_ENV = "HANDME_DATA"
DATA_ENTRIES = ("models/default", "objects", "scenes", "robots")
ENV_ID = "handme/Retrieve-v0"


def _holds_data(folder):
    return all(os.path.isdir(os.path.join(folder, e)) for e in DATA_ENTRIES)


def _find_data():
    """Points HANDME_DATA at the checkout the package was built from, unless it is set or
    that checkout no longer holds the data (then handme's own search applies)."""
    if os.environ.get(DATA_ENV):
        return
    checkout = built_from()
    if _holds_data(checkout):
        os.environ[DATA_ENV] = checkout


def _private_runtime_dir():
    """Where XDG_RUNTIME_DIR is unset (a container, CI), gives the process handme's private
    one, as the ``handme`` binary does: the graphics stack's Wayland probing would otherwise
    print ``error: XDG_RUNTIME_DIR is invalid or not set``."""
    if os.environ.get("XDG_RUNTIME_DIR") or not hasattr(os, "getuid"):
        return
    uid = os.getuid()
    folder = os.path.join(tempfile.gettempdir(), f"handme-runtime-{uid}")
    try:
        os.mkdir(folder, 0o700)
    except FileExistsError:
        pass
    except OSError:
        return
    st = os.lstat(folder)
    if stat.S_ISDIR(st.st_mode) and st.st_uid == uid and st.st_mode & 0o077 == 0:
        os.environ["XDG_RUNTIME_DIR"] = folder


_find_data()
_private_runtime_dir()


def data_dir():
    """The data folder handme uses; raises InputError naming every folder tried."""
    return _handme.data_dir()


from .env import RetrieveEnv, observation_arrays  # noqa: E402


def _adapt(retriever):
    """The callable the native run calls: the raw observation in, the user's scores out."""

    def call(raw):
        obs = observation_arrays(raw)
        scores = retriever(obs)
        return [float(s) for s in np.asarray(scores, dtype=np.float64).reshape(-1)]

    return call


def _callable_name(retriever):
    name = getattr(retriever, "__qualname__", None) or type(retriever).__name__
    module = getattr(retriever, "__module__", None)
    return f"python:{module}.{name}" if module else f"python:{name}"


def bench(
    scenes=None,
    retriever="embedding",
    episodes=None,
    seed=0,
    jobs=None,
    out="bench-out",
    answers="test",
    model=None,
    proxies=False,
    resume=False,
    keep_frames=False,
    shard=None,
    policy_timeout_s=10.0,
    name=None,
):
    """Runs the benchmark as ``handme bench`` does and returns the summary (``summary.json``)
    as a dict; ``out`` gets the same folder (results.jsonl, run.json, summary.json,
    summary.md, report.html, the crops).

    ``retriever`` is a built-in name (``"embedding"``, ``"random"``, ``"oracle"``,
    ``"external:CMD"``) or a callable: ``retriever(obs) -> scores``, one float per
    candidate, higher is better. ``obs`` is a dict: ``command`` (str), ``crops``
    (N x S x S x 3 uint8), ``ids`` (opaque ``c0``...), ``boxes_px``, ``visible_px``,
    ``occluded_fraction``, ``flagged_low_visibility`` (arrays of N), ``camera`` (dict),
    ``episode_id``. A callable that raises fails that episode as ``policy_error``. With
    ``jobs`` > 1 the episodes run on several threads and the callable is called from them,
    one call at a time. ``name`` is the retriever named in the records (a callable's
    default: ``python:<module>.<name>``).

    ``scenes``: scene file paths (None: every scene of the data folder's ``scenes/``);
    ``episodes``: per scene (None: each scene's count); the rest as ``handme bench``'s
    flags. Bad input raises InputError naming file, line and field.
    """
    if isinstance(scenes, (str, os.PathLike)):
        scenes = [scenes]
    scenes = [os.fspath(s) for s in (scenes or [])]
    callable_ = None
    if callable(retriever):
        callable_ = _adapt(retriever)
        label = name or _callable_name(retriever)
    elif isinstance(retriever, str):
        label = retriever
    else:
        raise TypeError(
            f"retriever={retriever!r}: expected a built-in name (embedding, random, oracle, "
            "external:CMD) or a callable returning one score per candidate"
        )
    text = _handme.bench(
        scenes,
        label,
        os.fspath(out),
        callable=callable_,
        episodes=episodes,
        seed=seed,
        jobs=jobs,
        answers=answers,
        model=None if model is None else os.fspath(model),
        proxies=proxies,
        resume=resume,
        keep_frames=keep_frames,
        shard=shard,
        policy_timeout_s=policy_timeout_s,
    )
    return json.loads(text)


def _register():
    import gymnasium

    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="handme.env:RetrieveEnv")


_register()
