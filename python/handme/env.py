"""``handme.RetrieveEnv``: one benchmark episode per gymnasium episode.

``reset`` lays the table out, settles it, renders the camera and cuts one crop per visible
object; ``step`` takes the chosen object's slot (or a score per slot), runs the scripted grasp
and scores the episode, exactly as ``handme bench`` does: for the same seed and scenes the
records (``info["record"]``) are the benchmark's, timing apart.
"""

import json
import os
import shutil
import string
import tempfile

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import _handme
from ._handme import InputError

#: Characters a command may hold (printable ASCII).
COMMAND_CHARSET = "".join(c for c in string.printable if c not in "\t\n\r\x0b\x0c")
COMMAND_MAX_LENGTH = 512
OPTIONS = ("episode",)


def observation_arrays(raw):
    """A native observation (byte buffers) as numpy arrays: the callable retriever's view."""
    n = len(raw["ids"])
    side = raw["crop_size"]
    return {
        "episode_id": raw["episode_id"],
        "command": raw["command"],
        "ids": list(raw["ids"]),
        "crops": np.frombuffer(raw["crops"], dtype=np.uint8).reshape(n, side, side, 3).copy(),
        "boxes_px": np.asarray(raw["boxes_px"], dtype=np.int64).reshape(n, 3),
        "visible_px": np.asarray(raw["visible_px"], dtype=np.int64),
        "occluded_fraction": np.asarray(raw["occluded_fraction"], dtype=np.float64),
        "flagged_low_visibility": np.asarray(raw["flagged_low_visibility"], dtype=bool),
        "camera": json.loads(raw["camera"]),
        "rgb_png": raw["rgb_png"],
        "depth_png": raw["depth_png"],
    }


class RetrieveEnv(gym.Env):
    """Fetch the object the command asks for by its use.

    Each episode is one benchmark episode of the planned suite and takes one step.

    - ``reset(seed=S)`` plans the suite as ``handme bench --seed S`` does and sets up its
      first episode; ``reset()`` the next one (after the last, the first again);
      ``options={"episode": k}`` episode ``k`` of the plan.
    - Observation: ``command`` (str), ``crops`` (N x 64 x 64 x 3 uint8, one slot per object on
      the table in world order, zeros where none), ``mask`` (N int8: 1 where the object is
      visible, a valid action); with ``frames=True`` also the camera's ``rgb`` (H x W x 3
      uint8), ``depth`` (H x W float32, metres along the camera's z, 0 where nothing was
      drawn) and ``ids`` (H x W uint32 instance ids: 1 table, 2 robot, 3 floor, objects from
      16). N is the most objects any scene of the suite places.
    - Action: the slot of the chosen object (``Discrete(N)``; sample a valid one with
      ``env.action_space.sample(mask=obs["mask"])``), or an array of N scores (the highest
      visible one is chosen; the scores are recorded as a retriever's are). A masked-out
      slot is a ``ValueError``. With a slot, the record's scores are 1 for it and 0 for the
      other visible objects.
    - ``step`` returns reward 1.0 for end-to-end success (the right object, grasped and
      lifted), else 0.0; ``terminated`` is always True. ``info``: ``episode_id``, ``index``,
      ``scene``, ``verb``, ``seed``; after ``step`` also ``failure`` (the reason, or None),
      ``failure_detail``, ``retrieval_top1``, ``grasp_success``, ``end_to_end_success``
      and ``record`` (the results.jsonl record without its ``timing``; with it:
      ``env.unwrapped.last_record``).
    - An episode that ended at setup (no visible object, no room for the layout) has an
      all-zero mask; any action returns its record (reward 0).

    Arguments: ``scenes`` (paths; None: the data folder's ``scenes/``), ``episodes`` (per
    scene; None: each scene's count), ``answers`` (``test``, ``train``, ``val``, ``any``),
    ``frames``, ``proxies`` (no real scans), ``out`` (where the crops are written; None: a
    temporary folder removed on ``close``), ``name`` (the retriever the records name),
    ``render_mode`` (None or ``"rgb_array"``: the camera frame).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 1}

    def __init__(
        self,
        scenes=None,
        episodes=None,
        answers="test",
        frames=False,
        proxies=False,
        out=None,
        name="gymnasium",
        render_mode=None,
    ):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode={render_mode!r}: expected None or 'rgb_array'")
        self.render_mode = render_mode
        if isinstance(scenes, (str, os.PathLike)):
            scenes = [scenes]
        scenes = [os.fspath(s) for s in (scenes or [])]
        self._tmp = None
        if out is None:
            self._tmp = tempfile.mkdtemp(prefix="handme-env-")
            out = self._tmp
        self._native = _handme.Env(
            scenes, os.fspath(out), episodes=episodes, answers=answers, proxies=proxies, name=name
        )
        self._slots = self._native.max_objects()
        self._side = self._native.crop_size()
        self._frames = bool(frames)
        space = {
            "command": spaces.Text(COMMAND_MAX_LENGTH, charset=COMMAND_CHARSET),
            "crops": spaces.Box(0, 255, (self._slots, self._side, self._side, 3), np.uint8),
            "mask": spaces.MultiBinary(self._slots),
        }
        self._frame_hw = None
        if self._frames:
            sizes = sorted(set(self._native.frame_sizes()))
            if len(sizes) != 1:
                raise InputError(
                    f"frames=True with cameras of {len(sizes)} sizes {sizes}: expected the "
                    "scenes' first cameras to share one width and height"
                )
            w, h = sizes[0]
            self._frame_hw = (h, w)
            space["rgb"] = spaces.Box(0, 255, (h, w, 3), np.uint8)
            space["depth"] = spaces.Box(0.0, np.inf, (h, w), np.float32)
            space["ids"] = spaces.Box(0, np.iinfo(np.uint32).max, (h, w), np.uint32)
        self.observation_space = spaces.Dict(space)
        self.action_space = spaces.Discrete(self._slots)
        self._next = 0
        self._raw = None
        self._obs = None
        self._rgb = None
        self.last_record = None

    # -- gymnasium --------------------------------------------------------------------

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = sorted(set(options) - set(OPTIONS))
        if unknown:
            raise ValueError(f"options {unknown}: expected only {list(OPTIONS)}")
        native = self._alive()
        if seed is not None:
            if int(seed) < 0:
                raise ValueError(f"seed={seed}: expected a seed >= 0")
            native.plan(int(seed))
            self._next = 0
        count = native.episode_count()
        index = options.get("episode", self._next)
        if not isinstance(index, (int, np.integer)) or not 0 <= int(index) < count:
            raise ValueError(
                f"options['episode']={index!r}: expected an episode index in [0, {count})"
            )
        index = int(index)
        raw = native.reset(index)
        self._next = (index + 1) % count
        self._raw = raw
        self._obs = self._observation(raw)
        return self._copy(self._obs), self._info(raw)

    def step(self, action):
        raw = self._raw
        if raw is None:
            raise RuntimeError("step() before reset(): each episode is one reset and one step")
        scores = [] if raw["finished"] else self._scores(action, raw)
        rec = json.loads(self._alive().act(scores))
        self._raw = None
        self.last_record = rec
        untimed = {k: v for k, v in rec.items() if k != "timing"}
        info = self._info(raw)
        info.update(
            failure=rec["failure"],
            failure_detail=rec["failure_detail"],
            retrieval_top1=rec["retrieval_top1"],
            grasp_success=rec["grasp_success"],
            end_to_end_success=rec["end_to_end_success"],
            record=untimed,
        )
        reward = 1.0 if rec["end_to_end_success"] else 0.0
        return self._copy(self._obs), reward, True, False, info

    def render(self):
        if self.render_mode == "rgb_array" and self._rgb is not None:
            return self._rgb.copy()
        return None

    def close(self):
        self._native = None
        self._raw = None
        if self._tmp is not None:
            shutil.rmtree(self._tmp, ignore_errors=True)
            self._tmp = None

    # -- helpers ------------------------------------------------------------------------

    def _alive(self):
        if self._native is None:
            raise RuntimeError("the environment is closed")
        return self._native

    def _info(self, raw):
        keys = ("episode_id", "index", "scene", "verb", "seed")
        return {k: raw[k] for k in keys}

    def _observation(self, raw):
        n, s = self._slots, self._side
        crops = np.zeros((n, s, s, 3), dtype=np.uint8)
        mask = np.zeros(n, dtype=np.int8)
        if not raw["finished"]:
            slots = list(raw["slots"])
            cut = np.frombuffer(raw["crops"], dtype=np.uint8).reshape(len(slots), s, s, 3)
            crops[slots] = cut
            mask[slots] = 1
        obs = {"command": raw["command"], "crops": crops, "mask": mask}
        self._rgb = self._frame(raw, "rgb", np.uint8, 3)
        if self._frames:
            obs["rgb"] = self._rgb
            obs["depth"] = self._frame(raw, "depth", np.dtype("<f4"), None).astype(np.float32)
            obs["ids"] = self._frame(raw, "ids", np.dtype("<u4"), None).astype(np.uint32)
        return obs

    def _frame(self, raw, key, dtype, channels):
        if raw["finished"]:
            if self._frame_hw is None:
                return None
            h, w = self._frame_hw
        else:
            h, w = raw["height"], raw["width"]
        shape = (h, w) if channels is None else (h, w, channels)
        if raw["finished"]:
            return np.zeros(shape, dtype=dtype)
        return np.frombuffer(raw[key], dtype=dtype).reshape(shape).copy()

    @staticmethod
    def _copy(obs):
        return {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in obs.items()}

    def _scores(self, action, raw):
        """One score per visible candidate, in the native order, for ``action``."""
        slots = list(raw["slots"])
        arr = np.asarray(action)
        if arr.ndim == 0 and np.issubdtype(arr.dtype, np.integer):
            slot = int(arr)
            if not 0 <= slot < self._slots:
                raise ValueError(
                    f"action {slot}: expected a candidate slot in [0, {self._slots})"
                )
            if slot not in slots:
                raise ValueError(
                    f"action {slot}: that candidate is masked out in episode "
                    f"{raw['episode_id']} (obs['mask'][{slot}] == 0: no object there, or not "
                    f"visible from the camera); expected one of the visible slots {slots}"
                )
            return [1.0 if s == slot else 0.0 for s in slots]
        if arr.shape == (self._slots,) and np.issubdtype(arr.dtype, np.number):
            scores = [float(arr[s]) for s in slots]
            if not all(np.isfinite(scores)):
                raise ValueError(f"scores {scores}: expected finite scores for the visible slots")
            return scores
        raise ValueError(
            f"action {action!r}: expected a candidate slot (int) or {self._slots} scores"
        )
