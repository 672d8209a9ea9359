"""Convert the paper's ML-Agents 0.15 ``.demo`` recordings into LeRobotDatasets (v3.0).

``lerobot-roman convert-mlagents PATH.demo --skill NAME --root DIR [--repo-id ID] [--fps 10]``

The ROMAN authors recorded 20 human demonstrations per expert in Unity with ML-Agents 0.15.1. This module reads
those files with a small protobuf wire-format decoder written for them (numpy only, no ``protobuf`` package) and
writes each one as a LeRobotDataset, one dataset per skill, with a ``meta/roman.json`` sidecar
(:data:`lerobot_roman.spec.ROMAN_META_FILE`).

File layout
-----------
Every message is a protobuf message preceded by its length as a varint (``WriteDelimitedTo``)::

    byte 0    DemonstrationMetaProto   api_version=1, demonstration_name=2, number_steps=3, number_episodes=4,
                                       mean_reward=5; zero padding up to byte 33
    byte 33   BrainParametersProto     vector_action_size=3 (packed int32), vector_action_descriptions=5,
                                       vector_action_space_type=6 (0 discrete, 1 continuous), brain_name=7,
                                       is_training=8
    then      AgentInfoActionPairProto × number_steps
                agent_info=1   AgentInfoProto: reward=7 (float), done=8, max_step_reached=9, id=10 (the episode
                               id), observations=13 (ObservationProto: shape=1, compression_type=2,
                               compressed_data=3, float_data=4 {data=1, packed float})
                action_info=2  AgentActionProto: vector_actions=1 (packed float)
    then      (the writer's leftovers, ignored) in ROMAN's files, an undelimited copy of the DemonstrationMeta body

ML-Agents' own loader stops after ``number_steps`` records, and so does :func:`read_demo`. A file that ends before
that count is truncated.

Episodes
--------
Each episode ends with a terminal record (``done``; in ROMAN's files reward 1000, the success bonus). Its action
is never executed, and a record's reward is the reward earned by the *previous* record's action (ML-Agents pairs
``obs_t, a_t`` with the reward and done of record ``t+1``). An episode with records ``0..T`` therefore becomes
``T`` frames ``(obs_t, a_t, next.reward = r_{t+1}, next.done = [t == T-1])``; the terminal record is not a frame
(its observation is kept as :attr:`DemoEpisode.terminal_observation`). The reward on an episode's first record
(shaping collected before the first decision) belongs to no action and is dropped. Records after the last terminal
one (an episode still running when the recording stopped; ROMAN's files have one such 21st episode, which is why
their meta says 21 episodes) are dropped as well.

Observations
------------
The paper's expert observations (Unity local frame, metres, y up) split into ``observation.state`` (the 8 common
proprioceptive values, :data:`COMMON_OBS_NAMES`) and ``observation.environment_state`` (the expert's targets, then
``dist_init_norm``), see :data:`EXPERT_LAYOUTS`. These are the paper's layouts, not the MuJoCo lab's
(:data:`lerobot_roman.spec.SKILL_OBS`): different frame, no gripper flag, and ``dist_init_norm`` is normalised by
the distance on the episode's first rewarded step. In the shipped files it holds a stale value for the first 7-8
frames of an episode (0 in the first episode, about the previous episode's last value later), then starts at 1;
the Pull file starts at 1 from the first frame. The files are named for 0.5 cm of noise (``...V9N05cm``); the noise
measured on the static targets has a standard deviation of 0.167 cm, a third of that (sidecar:
``noise_cm`` and ``noise_std_cm_measured``).

Actions: 4 values in [-1, 1], named :data:`lerobot_roman.spec.ACTION_NAMES` (velocity command x, y, z, gripper).
ROMAN's hand applies the recorded ``a[0]`` along Unity **y** (up), ``a[1]`` along z and ``a[2]`` along x (the
recorded actions correlate at 0.9-1.0 with the next ``hand_vel`` on exactly those axes), so the converter reorders
them to ``(a[2], a[0], a[1], a[3])``: ``ee_vel_cmd.x`` then drives ``hand_vel.x`` and so on, in the frame of the
observations. :func:`read_demo` keeps ML-Agents' order; the sidecar records the permutation
(``action_from_mlagents``).
"""

from __future__ import annotations

import json
import re
import shlex
import shutil
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lerobot_roman import spec
from lerobot_roman.datasets.writing import skip_identity_image_embedding

# ML-Agents' loader reads the delimited DemonstrationMeta at byte 0, then seeks here for BrainParameters.
BRAIN_PARAMS_OFFSET = 33
DEFAULT_FPS = 10  # one decision every 100 physics steps at 1 kHz
ROBOT_TYPE = "roman_unity_hand"
REWARD_KEY = spec.NEXT_REWARD_KEY
DONE_KEY = spec.NEXT_DONE_KEY


# --------------------------------------------------------------------------------------------------------------
# The paper's observation layout per expert.
# --------------------------------------------------------------------------------------------------------------
def _xyz(prefix: str) -> tuple[str, str, str]:
    return (f"{prefix}.x", f"{prefix}.y", f"{prefix}.z")


COMMON_OBS_NAMES: tuple[str, ...] = (
    *_xyz("hand_pos"),  # hand position, Unity local frame (y up), m
    *_xyz("hand_vel"),  # hand velocity, m/s (saturates near ±0.13)
    "finger_force.a",  # finger contact force / touched object's weight, in [0, 1]
    "finger_force.b",
)
DIST_INIT_NORM = "dist_init_norm"  # |hand - home| / (that distance on the first rewarded step), clipped to [0, 1]


@dataclass(frozen=True)
class ExpertLayout:
    """The observation vector of one of the paper's experts: :data:`COMMON_OBS_NAMES` then :attr:`extero`."""

    skill: str  # our name (lerobot_roman.spec.SKILLS)
    expert: str  # the paper's / ROMAN code's name
    extero: tuple[str, ...]  # → observation.environment_state, ends with dist_init_norm
    brain_aliases: tuple[str, ...] = ()  # ML-Agents behaviour names seen for this expert (without Expert/V9/_0)

    @property
    def names(self) -> tuple[str, ...]:
        return COMMON_OBS_NAMES + self.extero

    @property
    def size(self) -> int:
        return len(self.names)


EXPERT_LAYOUTS: dict[str, ExpertLayout] = {
    layout.skill: layout
    for layout in (
        ExpertLayout("pull_open", "Pull", (*_xyz("drawer_handle"), DIST_INIT_NORM), ("Pull",)),
        ExpertLayout(
            "pick_drop", "PickDrop", (*_xyz("lid"), *_xyz("unbox_target"), DIST_INIT_NORM), ("Unbox", "PickDrop")
        ),
        ExpertLayout("rotate_open", "RotateOpen", (*_xyz("door_handle"), DIST_INIT_NORM), ("RotateOpen",)),
        ExpertLayout(
            "pick_place",
            "PickPlace",
            (*_xyz("rack"), *_xyz("rack_target"), DIST_INIT_NORM),
            ("PickPlaceRack", "PickPlace"),
        ),
        ExpertLayout(
            "pick_insert",
            "PickInsert",
            (*_xyz("vial"), *_xyz("rack"), DIST_INIT_NORM),
            ("PickInsert", "PickInsertVial"),
        ),
        ExpertLayout("push", "Push", (*_xyz("rack"), *_xyz("conveyor_end"), DIST_INIT_NORM), ("Push",)),
        ExpertLayout(
            "push_button", "Button", (*_xyz("button"), "button_activated", DIST_INIT_NORM), ("Button", "PushButton")
        ),
    )
}

# ROMAN's hand applies the recorded a[0] along Unity y (up), a[1] along z, a[2] along x; a[3] is the gripper
# (latched dead zone at ±0.9). Dataset action[k] = recorded action[MLAGENTS_ACTION_ORDER[k]], i.e. x, y, z, gripper.
MLAGENTS_ACTION_ORDER: tuple[int, ...] = (2, 0, 1, 3)
ACTION_AXES: dict[str, str] = {
    spec.ACTION_NAMES[0]: "unity x (ML-Agents action 2)",
    spec.ACTION_NAMES[1]: "unity y, up (ML-Agents action 0)",
    spec.ACTION_NAMES[2]: "unity z (ML-Agents action 1)",
    spec.ACTION_NAMES[3]: "gripper (ML-Agents action 3): close <= -0.9, open >= 0.9, else hold",
}


def expert_layout(skill: str) -> ExpertLayout:
    """The paper's observation layout for ``skill``; a ValueError lists the valid skills."""
    if skill not in EXPERT_LAYOUTS:
        raise ValueError(f"unknown skill {skill!r}; valid skills: {', '.join(spec.SKILLS)}")
    return EXPERT_LAYOUTS[skill]


def skill_from_brain_name(brain_name: str) -> str | None:
    """Our skill for an ML-Agents behaviour name such as ``ExpertButtonV9_0?team=0``, or None if unrecognised."""
    core = re.sub(r"\?team=\d+$", "", brain_name)
    core = re.sub(r"_\d+$", "", core)
    core = re.sub(r"V\d+$", "", core)
    core = re.sub(r"^Expert", "", core).lower()
    for layout in EXPERT_LAYOUTS.values():
        if core in (a.lower() for a in layout.brain_aliases):
            return layout.skill
    return None


# --------------------------------------------------------------------------------------------------------------
# Parsed file.
# --------------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class DemoMeta:
    """``DemonstrationMetaProto``. ``number_episodes`` counts started episodes (ROMAN's files say 21 for 20)."""

    api_version: int
    demonstration_name: str
    number_steps: int
    number_episodes: int
    mean_reward: float


@dataclass(frozen=True)
class BrainParams:
    """``BrainParametersProto`` (the behaviour's action space; the observation size comes from the records)."""

    brain_name: str
    vector_action_size: tuple[int, ...]
    action_space: str  # "continuous" or "discrete"
    action_descriptions: tuple[str, ...] = ()
    is_training: bool = False


@dataclass
class DemoEpisode:
    """One complete episode as frames: ``observations[t]``, ``actions[t]`` and the reward/done that followed."""

    observations: np.ndarray  # (T, obs_size) float32
    actions: np.ndarray  # (T, action_size) float32, ML-Agents' order (see MLAGENTS_ACTION_ORDER)
    rewards: np.ndarray  # (T,) float32: reward of record t+1, i.e. earned by actions[t]
    dones: np.ndarray  # (T,) bool: True on the last frame only
    terminal_observation: np.ndarray  # (obs_size,) float32: the terminal record's observation (not a frame)
    terminal_reward: float  # == rewards[-1]
    max_step_reached: bool  # the episode was cut off by the step limit rather than ended by success/failure
    episode_id: int  # AgentInfoProto.id
    first_record: int  # index of the episode's first record in the file

    @property
    def length(self) -> int:
        return len(self.actions)


@dataclass
class DemoFile:
    """A fully decoded ``.demo`` file."""

    path: Path
    meta: DemoMeta
    brain: BrainParams
    episodes: list[DemoEpisode]
    obs_size: int
    action_size: int
    n_records: int
    incomplete_records: int = 0  # records after the last terminal record (an unfinished episode), dropped
    empty_episodes: int = 0  # terminal records directly after another terminal record (no frame), dropped
    trailing_bytes: int = 0  # bytes after the last record
    trailing_is_meta_copy: bool = False  # ...which are a copy of the DemonstrationMeta body (ML-Agents' writer)
    record_offsets: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64), repr=False)

    @property
    def n_frames(self) -> int:
        return sum(ep.length for ep in self.episodes)


# --------------------------------------------------------------------------------------------------------------
# Protobuf wire format.
# --------------------------------------------------------------------------------------------------------------
class DemoFormatError(ValueError):
    """A ``.demo`` file that cannot be decoded; :attr:`offset` is the byte where decoding failed."""

    def __init__(self, path: str | Path, what: str, offset: int):
        self.path, self.what, self.offset = str(path), what, int(offset)
        super().__init__(f"corrupt .demo file {path}: {what} at byte {offset}")


class _WireError(Exception):
    def __init__(self, what: str, offset: int):
        super().__init__(what)
        self.what, self.offset = what, offset


_VARINT, _I64, _LEN, _I32 = 0, 1, 2, 5


def _varint(buf: bytes, pos: int, end: int) -> tuple[int, int]:
    start, result, shift = pos, 0, 0
    while True:
        if pos >= end:
            raise _WireError("truncated varint", start)
        b = buf[pos]
        pos += 1
        result |= (b & 0x7F) << shift
        if b < 0x80:
            return result, pos
        shift += 7
        if shift >= 70:
            raise _WireError("varint longer than 10 bytes", start)


def _int32(v: int) -> int:
    v &= 0xFFFFFFFF
    return v - (1 << 32) if v & 0x80000000 else v


def _fields(buf: bytes, start: int, end: int, msg: str) -> Iterator[tuple[int, int, object, int]]:
    """Yield ``(field number, wire type, value, byte offset of the key)`` for the message in ``buf[start:end]``.

    The value is an int (varint), the offset of the payload (fixed32/fixed64) or ``(begin, end)`` (length-delimited).
    """
    pos = start
    while pos < end:
        at = pos
        key, pos = _varint(buf, pos, end)
        num, wt = key >> 3, key & 7
        if num == 0:
            raise _WireError(f"{msg}: field number 0", at)
        if wt == _VARINT:
            val, pos = _varint(buf, pos, end)
        elif wt == _I32 or wt == _I64:
            size = 4 if wt == _I32 else 8
            if pos + size > end:
                raise _WireError(f"{msg} field {num}: truncated {8 * size}-bit value", pos)
            val, pos = pos, pos + size
        elif wt == _LEN:
            n, body = _varint(buf, pos, end)
            if body + n > end:
                raise _WireError(f"{msg} field {num}: length {n} runs past the end of its message (byte {end})", pos)
            val, pos = (body, body + n), body + n
        else:
            raise _WireError(f"{msg} field {num}: invalid wire type {wt}", at)
        yield num, wt, val, at


def _expect(msg: str, num: int, wt: int, allowed: tuple[int, ...], at: int) -> None:
    if wt not in allowed:
        raise _WireError(f"{msg} field {num} has wire type {wt}, expected {' or '.join(map(str, allowed))}", at)


def _f32(buf: bytes, pos: int) -> float:
    return float(np.frombuffer(buf, "<f4", 1, pos)[0])


def _string(buf: bytes, span: tuple[int, int], msg: str, at: int) -> str:
    try:
        return buf[span[0] : span[1]].decode("utf-8")
    except UnicodeDecodeError:
        raise _WireError(f"{msg}: invalid UTF-8 string", at) from None


def _floats(buf: bytes, num: int, wt: int, val, msg: str, at: int) -> np.ndarray:
    """A repeated float field occurrence: packed (one length-delimited run) or one unpacked fixed32."""
    _expect(msg, num, wt, (_LEN, _I32), at)
    if wt == _I32:
        return np.frombuffer(buf, "<f4", 1, val)
    begin, end = val
    if (end - begin) % 4:
        raise _WireError(f"{msg}: packed floats of {end - begin} bytes (not a multiple of 4)", at)
    return np.frombuffer(buf, "<f4", (end - begin) // 4, begin)


def _ints(buf: bytes, num: int, wt: int, val, msg: str, at: int) -> list[int]:
    """A repeated int32 field occurrence: packed or one unpacked varint."""
    _expect(msg, num, wt, (_LEN, _VARINT), at)
    if wt == _VARINT:
        return [_int32(val)]
    out, pos = [], val[0]
    while pos < val[1]:
        v, pos = _varint(buf, pos, val[1])
        out.append(_int32(v))
    return out


# --------------------------------------------------------------------------------------------------------------
# Messages.
# --------------------------------------------------------------------------------------------------------------
def _parse_meta(buf: bytes, start: int, end: int) -> DemoMeta:
    m = "DemonstrationMeta"
    values: dict = {"api_version": 0, "demonstration_name": "", "number_steps": 0, "number_episodes": 0}
    mean_reward = 0.0
    for num, wt, val, at in _fields(buf, start, end, m):
        if num in (1, 3, 4):
            _expect(m, num, wt, (_VARINT,), at)
            values[{1: "api_version", 3: "number_steps", 4: "number_episodes"}[num]] = _int32(val)
        elif num == 2:
            _expect(m, num, wt, (_LEN,), at)
            values["demonstration_name"] = _string(buf, val, m, at)
        elif num == 5:
            _expect(m, num, wt, (_I32,), at)
            mean_reward = _f32(buf, val)
    return DemoMeta(mean_reward=mean_reward, **values)


def _parse_brain(buf: bytes, start: int, end: int) -> BrainParams:
    m = "BrainParameters"
    sizes: list[int] = []
    descriptions: list[str] = []
    space, name, training = 0, "", False
    for num, wt, val, at in _fields(buf, start, end, m):
        if num == 3:
            sizes += _ints(buf, num, wt, val, m, at)
        elif num == 5:
            _expect(m, num, wt, (_LEN,), at)
            descriptions.append(_string(buf, val, m, at))
        elif num == 6:
            _expect(m, num, wt, (_VARINT,), at)
            space = val
        elif num == 7:
            _expect(m, num, wt, (_LEN,), at)
            name = _string(buf, val, m, at)
        elif num == 8:
            _expect(m, num, wt, (_VARINT,), at)
            training = bool(val)
    if space not in (0, 1):
        raise _WireError(f"{m}: unknown vector_action_space_type {space}", start)
    return BrainParams(name, tuple(sizes), "continuous" if space == 1 else "discrete", tuple(descriptions), training)


def _parse_observation(buf: bytes, start: int, end: int, out: list[np.ndarray]) -> None:
    m = "ObservationProto"
    shape: list[int] = []
    data: list[np.ndarray] = []
    for num, wt, val, at in _fields(buf, start, end, m):
        if num == 1:
            shape += _ints(buf, num, wt, val, m, at)
        elif num == 2:
            _expect(m, num, wt, (_VARINT,), at)
            if val != 0:
                raise _WireError(f"{m}: compressed (visual) observations are not supported", at)
        elif num == 3:
            raise _WireError(f"{m}: compressed (visual) observations are not supported", at)
        elif num == 4:
            _expect(m, num, wt, (_LEN,), at)
            for num2, wt2, val2, at2 in _fields(buf, val[0], val[1], "ObservationProto.FloatData"):
                if num2 == 1:
                    data.append(_floats(buf, num2, wt2, val2, "ObservationProto.FloatData", at2))
    values = np.concatenate(data) if data else np.zeros(0, np.float32)
    if shape and int(np.prod(shape)) != len(values):
        raise _WireError(f"{m}: shape {shape} does not match its {len(values)} values", start)
    out.append(values)


def _parse_record(buf: bytes, start: int, end: int):
    """One AgentInfoActionPair → (obs, action, reward, done, max_step_reached, id)."""
    obs: list[np.ndarray] = []
    acts: list[np.ndarray] = []
    reward, done, max_step, agent_id = 0.0, False, False, 0
    have_info = False
    for num, wt, val, at in _fields(buf, start, end, "AgentInfoActionPair"):
        if num == 1:
            _expect("AgentInfoActionPair", num, wt, (_LEN,), at)
            have_info = True
            m = "AgentInfo"
            for n2, w2, v2, a2 in _fields(buf, val[0], val[1], m):
                if n2 == 7:
                    _expect(m, n2, w2, (_I32,), a2)
                    reward = _f32(buf, v2)
                elif n2 in (8, 9):
                    _expect(m, n2, w2, (_VARINT,), a2)
                    if n2 == 8:
                        done = bool(v2)
                    else:
                        max_step = bool(v2)
                elif n2 == 10:
                    _expect(m, n2, w2, (_VARINT,), a2)
                    agent_id = _int32(v2)
                elif n2 == 13:
                    _expect(m, n2, w2, (_LEN,), a2)
                    _parse_observation(buf, v2[0], v2[1], obs)
        elif num == 2:
            _expect("AgentInfoActionPair", num, wt, (_LEN,), at)
            for n2, w2, v2, a2 in _fields(buf, val[0], val[1], "AgentAction"):
                if n2 == 1:
                    acts.append(_floats(buf, n2, w2, v2, "AgentAction", a2))
    if not have_info:
        raise _WireError("AgentInfoActionPair without agent_info", start)
    o = np.concatenate(obs) if obs else np.zeros(0, np.float32)
    a = np.concatenate(acts) if acts else np.zeros(0, np.float32)
    return o, a, reward, done, max_step, agent_id


# --------------------------------------------------------------------------------------------------------------
# Reading a file.
# --------------------------------------------------------------------------------------------------------------
def read_demo(path: str | Path) -> DemoFile:
    """Decode a whole ML-Agents 0.15 ``.demo`` file (nothing is written).

    Raises :class:`DemoFormatError` (a ValueError naming the byte where decoding failed) for a truncated or corrupt
    file, FileNotFoundError if it does not exist.
    """
    path = Path(path)
    buf = path.read_bytes()
    try:
        return _read(path, buf)
    except _WireError as e:
        raise DemoFormatError(path, e.what, e.offset) from None


def _read(path: Path, buf: bytes) -> DemoFile:
    size = len(buf)
    if size == 0:
        raise _WireError("empty file", 0)
    n, pos = _varint(buf, 0, size)
    if pos + n > size:
        raise _WireError(f"truncated DemonstrationMeta ({n} bytes declared)", 0)
    if pos + n > BRAIN_PARAMS_OFFSET:
        raise _WireError(
            f"DemonstrationMeta length {n} overruns the {BRAIN_PARAMS_OFFSET}-byte header (not a .demo file?)", 0
        )
    meta_span = (pos, pos + n)
    meta = _parse_meta(buf, *meta_span)
    if size < BRAIN_PARAMS_OFFSET:
        raise _WireError("truncated header", size)

    n, pos = _varint(buf, BRAIN_PARAMS_OFFSET, size)
    if pos + n > size:
        raise _WireError(f"truncated BrainParameters ({n} bytes declared)", BRAIN_PARAMS_OFFSET)
    brain = _parse_brain(buf, pos, pos + n)
    pos += n
    if brain.action_space != "continuous":
        raise _WireError(f"BrainParameters: {brain.action_space} actions are not supported", BRAIN_PARAMS_OFFSET)
    action_size = int(sum(brain.vector_action_size))

    expected = meta.number_steps if meta.number_steps > 0 else None
    offsets: list[int] = []
    obs_l: list[np.ndarray] = []
    act_l: list[np.ndarray] = []
    rew_l: list[float] = []
    done_l: list[bool] = []
    msr_l: list[bool] = []
    id_l: list[int] = []
    while pos < size and (expected is None or len(offsets) < expected):
        at = pos
        n, body = _varint(buf, pos, size)
        i = len(offsets)
        if body + n > size:
            raise _WireError(
                f"truncated record {i} ({n} bytes declared, {size - body} present)", at
            )
        o, a, r, d, ms, aid = _parse_record(buf, body, body + n)
        if obs_l and len(o) != len(obs_l[0]):
            raise _WireError(f"record {i} has {len(o)} observation values, record 0 has {len(obs_l[0])}", at)
        if len(a) != action_size:
            raise _WireError(f"record {i} has {len(a)} action values, BrainParameters says {action_size}", at)
        if not (np.isfinite(o).all() and np.isfinite(a).all() and np.isfinite(r)):
            raise _WireError(f"record {i} holds a non-finite (NaN/inf) value", at)
        offsets.append(at)
        obs_l.append(o)
        act_l.append(a)
        rew_l.append(r)
        done_l.append(d)
        msr_l.append(ms)
        id_l.append(aid)
        pos = body + n
    if expected is not None and len(offsets) < expected:
        raise _WireError(
            f"truncated: only {len(offsets)} of the {expected} records announced by DemonstrationMeta.number_steps, "
            f"the file ends",
            size,
        )
    if not offsets:
        raise _WireError("no AgentInfoActionPair records", pos)
    if len(obs_l[0]) == 0:
        raise _WireError("the records hold no vector observation", offsets[0])

    obs = np.stack(obs_l).astype(np.float32, copy=False)
    act = np.stack(act_l).astype(np.float32, copy=False)
    rew = np.asarray(rew_l, np.float32)
    ends_mask = np.asarray(done_l) | np.asarray(msr_l)

    episodes: list[DemoEpisode] = []
    empty, start = 0, 0
    for end in np.flatnonzero(ends_mask):
        end = int(end)
        if end == start:
            empty += 1
        else:
            dones = np.zeros(end - start, bool)
            dones[-1] = True
            episodes.append(
                DemoEpisode(
                    observations=obs[start:end],
                    actions=act[start:end],
                    rewards=rew[start + 1 : end + 1],
                    dones=dones,
                    terminal_observation=obs[end],
                    terminal_reward=float(rew[end]),
                    max_step_reached=bool(msr_l[end]),
                    episode_id=id_l[end],
                    first_record=start,
                )
            )
        start = end + 1
    if not episodes:
        raise _WireError("no complete episode (no record with done or max_step_reached)", offsets[0])

    tail = buf[pos:]
    return DemoFile(
        path=path,
        meta=meta,
        brain=brain,
        episodes=episodes,
        obs_size=obs.shape[1],
        action_size=action_size,
        n_records=len(offsets),
        incomplete_records=len(offsets) - start,
        empty_episodes=empty,
        trailing_bytes=len(tail),
        trailing_is_meta_copy=bool(tail) and tail == buf[meta_span[0] : meta_span[1]],
        record_offsets=np.asarray(offsets, np.int64),
    )


def check_layout(demo: DemoFile, skill: str) -> ExpertLayout:
    """The layout for ``skill`` after checking it fits ``demo`` (observation and action sizes, behaviour name)."""
    layout = expert_layout(skill)
    if demo.obs_size != layout.size:
        fits = [s for s, lay in EXPERT_LAYOUTS.items() if lay.size == demo.obs_size]
        raise ValueError(
            f"{demo.path.name}: --skill {skill} (the paper's {layout.expert} expert) expects {layout.size} "
            f"observation values per record, the file has {demo.obs_size}"
            + (f"; skills with {demo.obs_size}: {', '.join(fits)}" if fits else "")
        )
    if demo.action_size != spec.ACTION_DIM:
        raise ValueError(f"{demo.path.name}: expected {spec.ACTION_DIM} actions per record, found {demo.action_size}")
    from_brain = skill_from_brain_name(demo.brain.brain_name)
    if from_brain is not None and from_brain != skill:
        raise ValueError(
            f"{demo.path.name}: behaviour {demo.brain.brain_name!r} is the {EXPERT_LAYOUTS[from_brain].expert} "
            f"expert (--skill {from_brain}), not --skill {skill}"
        )
    return layout


# --------------------------------------------------------------------------------------------------------------
# Writing a LeRobotDataset.
# --------------------------------------------------------------------------------------------------------------
def dataset_features(layout: ExpertLayout) -> dict[str, dict]:
    """The LeRobotDataset features of a converted file (LeRobot adds timestamp/frame_index/... itself)."""
    return {
        spec.OBS_STATE_KEY: {"dtype": "float32", "shape": (len(COMMON_OBS_NAMES),), "names": list(COMMON_OBS_NAMES)},
        spec.OBS_ENV_STATE_KEY: {"dtype": "float32", "shape": (len(layout.extero),), "names": list(layout.extero)},
        spec.ACTION_KEY: {"dtype": "float32", "shape": (spec.ACTION_DIM,), "names": list(spec.ACTION_NAMES)},
        REWARD_KEY: {"dtype": "float32", "shape": (1,), "names": None},
        DONE_KEY: {"dtype": "bool", "shape": (1,), "names": None},
    }


def nominal_noise_cm(demo_name: str) -> float | None:
    """The noise level in a ROMAN demo name such as ``ButtonV9N05cm`` (0.5 cm), or None."""
    m = re.search(r"N(\d)(\d)cm$", demo_name)
    return float(f"{m.group(1)}.{m.group(2)}") if m else None


def measured_noise_std_cm(demo: DemoFile) -> float | None:
    """An estimate (cm) of the standard deviation of the observation noise on the exteroceptive positions.

    Uses the targets that stay within 2 cm during an episode: the noise is fresh per decision, so the difference of
    consecutive readings has σ·√2; a median absolute deviation ignores the few steps where a target moves.
    """
    n_common = len(COMMON_OBS_NAMES)
    diffs = []
    for ep in demo.episodes:
        for j in range(n_common, demo.obs_size - 1):  # targets (and the button flag), not dist_init_norm
            x = ep.observations[:, j].astype(np.float64)
            if 0 < np.ptp(x) < 0.02:
                diffs.append(np.diff(x))
    if not diffs:
        return None
    d = np.concatenate(diffs)
    return round(float(1.4826 * np.median(np.abs(d - np.median(d))) / np.sqrt(2)) * 100, 3)


def default_repo_id(skill: str) -> str:
    return f"lerobot_roman/mlagents_{skill}"


def convert_demo(
    path: str | Path,
    skill: str,
    root: str | Path,
    repo_id: str | None = None,
    fps: int = DEFAULT_FPS,
) -> Path:
    """Convert ``path`` into a LeRobotDataset at ``root`` (which must not exist); returns ``root``.

    The whole file is decoded and checked before anything is written, and a write that fails midway removes
    ``root`` again, so there is never a partial dataset.
    """
    return convert_file(path, skill, root, repo_id, fps)[0]


def convert_file(path, skill, root, repo_id=None, fps: int = DEFAULT_FPS) -> tuple[Path, DemoFile, str]:
    """:func:`convert_demo`, returning ``(root, the decoded file, the repo id written)``."""
    from lerobot_roman.commands.convert_mlagents import argv as convert_mlagents_argv

    expert_layout(skill)  # unknown skill → ValueError before touching anything
    root = Path(root)
    if root.exists():
        raise FileExistsError(f"--root {root} already exists; pick a new folder (it is left untouched)")
    if isinstance(fps, bool) or not isinstance(fps, int) or fps <= 0:
        raise ValueError(f"fps must be a positive integer, got {fps!r}")
    demo = read_demo(path)
    layout = check_layout(demo, skill)
    repo_id = repo_id or default_repo_id(skill)
    command = shlex.join(convert_mlagents_argv(demo=path, skill=skill, root=root, repo_id=repo_id, fps=fps))
    try:
        _write(demo, layout, root, repo_id, fps, command)
    except FileExistsError:
        raise  # root appeared meanwhile (LeRobotDataset.create): not ours to remove
    except BaseException:
        shutil.rmtree(root, ignore_errors=True)  # never leave a partial dataset behind
        raise
    return root, demo, repo_id


def _write(demo: DemoFile, layout: ExpertLayout, root: Path, repo_id: str, fps: int, command: str) -> None:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    task = spec.SKILL_DESCRIPTIONS[layout.skill]
    n_state = len(COMMON_OBS_NAMES)
    ds = LeRobotDataset.create(
        repo_id,
        fps=fps,
        root=root,
        features=dataset_features(layout),
        robot_type=ROBOT_TYPE,
        use_videos=False,
    )
    try:
        with skip_identity_image_embedding():
            for ep in demo.episodes:
                obs = ep.observations.astype(np.float32, copy=False)
                act = ep.actions[:, MLAGENTS_ACTION_ORDER].astype(np.float32, copy=False)
                rew = ep.rewards.astype(np.float32, copy=False)
                for t in range(ep.length):
                    ds.add_frame(
                        {
                            spec.OBS_STATE_KEY: obs[t, :n_state],
                            spec.OBS_ENV_STATE_KEY: obs[t, n_state:],
                            spec.ACTION_KEY: act[t],
                            REWARD_KEY: rew[t : t + 1],
                            DONE_KEY: ep.dones[t : t + 1],
                            "task": task,
                        }
                    )
                ds.save_episode()
    finally:
        ds.finalize()

    sidecar = {
        "kind": "skill",
        "skill": layout.skill,
        "scenarios": [],
        "noise_cm": nominal_noise_cm(demo.meta.demonstration_name),  # the file's label (the paper's convention)
        "noise_std_cm_measured": measured_noise_std_cm(demo),
        "generator": "lerobot_roman.datasets.mlagents",
        "source": "mlagents",
        "source_file": demo.path.name,
        "frame": "unity (y up)",
        "command": command,
        "expert": layout.expert,
        "brain_name": demo.brain.brain_name,
        "demonstration_name": demo.meta.demonstration_name,
        "api_version": demo.meta.api_version,
        "episodes": len(demo.episodes),
        "frames": demo.n_frames,
        "dropped_incomplete_records": demo.incomplete_records,
        "action_axes": ACTION_AXES,
        "action_from_mlagents": list(MLAGENTS_ACTION_ORDER),
    }
    meta_file = root / spec.ROMAN_META_FILE
    meta_file.parent.mkdir(parents=True, exist_ok=True)
    meta_file.write_text(json.dumps(sidecar, indent=2) + "\n")
