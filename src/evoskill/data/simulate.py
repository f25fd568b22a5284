"""A simulated Robonaut reach-and-grasp dataset with known qualitative states.

Layout (thesis 2.x, "Robonaut Sensory-Motor Feature Space"): an arm stream of 62 channels at
10 Hz and a hand stream of 48 channels at 31.25 Hz (about 3x the arm rate, as on Robonaut),
for 9 locations x 5 repetitions. The eight sensor groups of thesis 4.3 are AF (wrist force),
AM (wrist moment), SF (shoulder force), SM (shoulder moment), JTS (shoulder joint torques:
roll, pitch, yaw), JTA (the other arm joint torques: elbow, wrist roll, pitch, yaw), T (19
tactile sensors) and FF (5 finger forces). The remaining channels (hand pose matrices, orbit
angles, arm and finger joint positions, finger joint torques) are recorded but belong to no
group.

Generative model
----------------
Task. Six episodes -- reach, envelop, grasp, tug, release, withdraw -- pass eleven segments
whose qualitative states (labels 1..6) read 1,2,3,4,5,6,5,4,3,2,1: withdraw and release pass
the states of reach and envelop in reverse (the symmetry of thesis 4.5). Segment durations
vary per repetition (log-normal, 20 %) and per location (10 %); a repetition lasts about a
minute. Transitions between states are smooth (a Gaussian-blurred step of 0.3 s), so samples
leave trails between clusters, as the thesis observed.

Informative groups. Each state has a prototype in SF, SM and T; the sample is the blend of
the prototypes weighted by the blurred state indicator, plus Gaussian noise. No single group
and no pair of them separates all six states: SF alone cannot tell states 3/4 or 5/6 apart,
SM cannot tell 1/2 or 5/6, T cannot tell 1/2 or 3/4. Only SF, SM and T together identify
every state. The shoulder vectors are slightly rotated per location (posture).

Distractors. AF and AM carry a large posture-dependent offset per location, a slow drift, a
three-regime Markov process of their own (unrelated to the task), Student-t noise (3 degrees
of freedom) and contact glitches (spikes at contact onsets and at random times). JTS and JTA
are gravity torques of the arm posture, which moves from home to the location's target during
reach and back during withdraw: dominated by location, with drift and heavy-tailed noise. FF
rises during contact with a magnitude and onset lag that vary wildly between repetitions, on
top of regimes of their own, drift and glitches. A model on all groups is therefore pulled
towards location and regimes instead of the task.

Values are quantised to 1e-4 (sensor resolution), so a written dataset reads back exactly.

Scaling (``Scale``, for measuring cost): more or fewer recordings (5 repetitions per location),
longer segments, more or fewer channels per group (the extra channels are fixed random
mixtures of the group's channels plus noise; fewer keeps the first ones) and more groups (each
extra group is a fixed random rotation of an existing group plus noise, so copies of SF, SM
and T are informative too). ``SURGICAL`` is a preset of that size: 38 recordings, about 40k
samples at 10 Hz, 76 channels in 16 groups.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import tomli_w
from scipy.special import ndtr

from evoskill.data.folder import assemble_recording, finish_dataset
from evoskill.data.model import Dataset
from evoskill.data.spec import preprocess_settings
from evoskill.data.tables import Table
from evoskill.data.writer import write_folder, write_table
from evoskill.errors import DatasetError

ARM_RATE_HZ = 10.0
HAND_RATE_HZ = 31.25
N_LOCATIONS = 9
N_REPETITIONS = 5
N_STATES = 6
SEGMENT_STATES = np.array([0, 1, 2, 3, 4, 5, 4, 3, 2, 1, 0])
SEGMENT_SECONDS = np.array([4.0, 6.0, 5.0, 5.0, 5.0, 7.0, 5.0, 5.0, 5.0, 6.0, 4.0])
TRANSITION_BLUR_S = 0.3
DECIMALS = 4  # sensor resolution 1e-4
INFORMATIVE_GROUPS = ("SF", "SM", "T")

_AXES = ("x", "y", "z")
_JOINTS = ("shoulder_roll", "shoulder_pitch", "shoulder_yaw", "elbow", "wrist_roll", "wrist_pitch", "wrist_yaw")
_FINGERS = ("thumb", "index", "middle", "ring", "pinkie")
_FINGER_JOINTS = (
    "thumb_yaw", "thumb_pitch", "thumb_curl", "index_yaw", "index_pitch", "index_curl",
    "middle_yaw", "middle_pitch", "middle_curl", "palm_cup", "ring_curl", "pinkie_curl",
)  # fmt: skip
_TACTILE = (
    "thumb_front_base", "thumb_front_tip", "thumb_side_base", "thumb_side_tip",
    "index_base", "index_middle", "index_tip", "middle_base", "middle_middle", "middle_tip",
    "palm_ring", "palm_middle", "palm_index", "ring_base", "ring_middle", "ring_tip",
    "pinkie_base", "pinkie_middle", "pinkie_tip",
)  # fmt: skip

GROUPS = {
    "AF": tuple(f"wrist_force_{a}" for a in _AXES),
    "AM": tuple(f"wrist_moment_{a}" for a in _AXES),
    "SF": tuple(f"shoulder_force_{a}" for a in _AXES),
    "SM": tuple(f"shoulder_moment_{a}" for a in _AXES),
    "JTA": tuple(f"joint_torque_{j}" for j in _JOINTS[3:]),
    "JTS": tuple(f"joint_torque_{j}" for j in _JOINTS[:3]),
    "T": tuple(f"tactile_{s}" for s in _TACTILE),
    "FF": tuple(f"finger_force_{f}" for f in _FINGERS),
}
ARM_COLUMNS = (
    tuple(f"hand_pose_actual_{r}{c}" for r in range(4) for c in range(4))
    + ("orbit_actual",)
    + tuple(f"hand_pose_command_{r}{c}" for r in range(4) for c in range(4))
    + tuple(f"orbit_command_{i}" for i in range(1, 4))
    + GROUPS["AF"] + GROUPS["AM"] + GROUPS["SF"] + GROUPS["SM"]
    + tuple(f"joint_position_{j}" for j in _JOINTS)
    + GROUPS["JTS"] + GROUPS["JTA"]
)  # fmt: skip
HAND_GROUPS = ("T", "FF")
HAND_COLUMNS = (
    GROUPS["FF"]
    + tuple(f"finger_position_{j}" for j in _FINGER_JOINTS)
    + tuple(f"finger_torque_{j}" for j in _FINGER_JOINTS)
    + GROUPS["T"]
)

# Prototypes of the informative groups, one row per state. Equal rows are the pairs of states
# that group alone cannot tell apart (see the module docstring).
_SF = np.array([[10, 0, -4], [-8, 3, -4], [-6, 4, 7], [-6, 4, 7], [3, -8, 6], [3, -8, 6]], float)
_SM = np.array([[0, -6, 3], [0, -6, 3], [5, 3, 2], [-4, 2, -5], [-1, -4, -6], [-1, -4, -6]], float)
_T_LEVEL = np.array([0.0, 0.0, 0.6, 0.6, 2.0, 2.0])  # contact strength per state


def _tactile_prototypes() -> np.ndarray:
    """19 tactile channels per state: none, none, light palm touch x2, full grasp, tug."""
    palm = np.isin(np.arange(19), [10, 11, 12, 4, 7])
    tips = np.isin(np.arange(19), [1, 3, 6, 9, 15, 18])
    grasp = np.linspace(1.0, 0.5, 19)
    proto = np.zeros((N_STATES, 19))
    proto[2] = proto[3] = 0.8 * palm
    proto[4] = grasp
    proto[5] = 0.5 * grasp + 1.4 * tips
    return proto


@dataclass(frozen=True)
class _Location:
    target_posture: np.ndarray  # 7 joint angles at the grasp
    shoulder_rotation: np.ndarray  # 3x3, small
    wrist_offset: np.ndarray  # 6: AF, AM bias from posture
    speed: float


def _rotation(rng: np.random.Generator, max_angle: float) -> np.ndarray:
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    angle = rng.uniform(-max_angle, max_angle)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def _smooth_random(rng: np.random.Generator, n_channels: int, scale: float):
    """A slow drift: a few random low-frequency sinusoids per channel, evaluable at any time."""
    freqs = rng.uniform(0.005, 0.04, size=(3, n_channels))
    phases = rng.uniform(0, 2 * np.pi, size=(3, n_channels))
    amps = rng.normal(scale=scale / np.sqrt(3), size=(3, n_channels))
    return lambda t: np.einsum("kc,tkc->tc", amps, np.sin(2 * np.pi * freqs * t[:, None, None] + phases))


def _regimes(rng: np.random.Generator, duration: float, n_channels: int, scale: float):
    """A three-regime Markov process of its own (mean dwell 8 s), evaluable at any time."""
    switches = np.cumsum(rng.exponential(8.0, size=int(duration / 2) + 10))
    regime = rng.integers(0, 3, size=len(switches) + 1)
    levels = rng.normal(scale=scale, size=(3, n_channels))
    return lambda t: levels[regime[np.searchsorted(switches, t)]]


def _glitches(rng, t, onsets, n_channels, scale):
    """Short spikes at the given onset times and at random times (about one per 15 s)."""
    out = np.zeros((len(t), n_channels))
    times = np.concatenate([onsets + rng.normal(0, 0.2, len(onsets)), rng.uniform(0, t[-1], int(t[-1] / 15) + 1)])
    for when in times:
        width = rng.uniform(0.1, 0.4)
        mask = np.abs(t - when) < width
        out[mask] += rng.standard_t(2, size=n_channels) * scale
    return out


def _state_weights(t: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    """Blurred one-hot of the segment at times t, summed per state: rows sum to 1."""
    edges = ndtr((t[:, None] - bounds[None, :]) / TRANSITION_BLUR_S)  # P(past boundary k)
    edges = np.hstack([np.ones((len(t), 1)), edges[:, 1:-1], np.zeros((len(t), 1))])
    segments = edges[:, :-1] - edges[:, 1:]
    weights = np.zeros((len(t), N_STATES))
    np.add.at(weights.T, SEGMENT_STATES, segments.T)
    return weights


def _progress(t: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    """Arm posture progress: 0 at home, 1 at the target; moves during reach and withdraw."""
    reach = np.clip((t - bounds[0]) / (bounds[3] - bounds[0]), 0, 1)
    back = np.clip((t - bounds[8]) / (bounds[11] - bounds[8]), 0, 1)
    smooth = lambda x: x * x * (3 - 2 * x)  # noqa: E731 - smoothstep
    return smooth(reach) - smooth(back)


@dataclass(frozen=True)
class Scale:
    """The size of the simulated dataset; the default is ``builtin:robonaut``."""

    recordings: int = N_LOCATIONS * N_REPETITIONS
    duration: float = 1.0  # segment durations x this
    channels: float = 1.0  # channels per group x this (rounded, at least 1)
    groups: int = len(GROUPS)

    def check(self) -> Scale:
        for key, value, low, high in (("recordings", self.recordings, 1, 1000), ("groups", self.groups, 1, 64)):
            if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
                raise DatasetError(f"{key} must be an integer in [{low}, {high}], got {value!r}")
        for key, value, high in (("duration scale", self.duration, 50.0), ("channels scale", self.channels, 20.0)):
            if not 0 < value <= high:
                raise DatasetError(f"{key} must be in (0, {high:g}], got {value!r}")
        return self

    @property
    def locations(self) -> int:
        return math.ceil(self.recordings / N_REPETITIONS)


SURGICAL = Scale(recordings=38, duration=1.75, channels=0.85, groups=16)


def scaled_groups(scale: Scale = Scale()) -> dict[str, tuple[str, ...]]:
    """The groups of a scaled dataset: resized originals, then copies named SF2, SM2, ..."""
    groups = {}
    for name, columns in list(GROUPS.items())[: scale.groups]:
        size = max(1, round(len(columns) * scale.channels))
        groups[name] = columns[:size] + tuple(f"{name}_mix{i + 1}" for i in range(size - len(columns)))
    for i in range(max(0, scale.groups - len(GROUPS))):
        source, copy = list(GROUPS)[i % len(GROUPS)], i // len(GROUPS) + 2
        groups[f"{source}{copy}"] = tuple(f"{c}_copy{copy}" for c in groups[source])
    return groups


def _widening(seed: int, scale: Scale) -> dict[str, tuple[str, np.ndarray]]:
    """New group -> (the group it is made from, the fixed map from that group's channels)."""
    rng = np.random.default_rng([seed, 1])
    groups = scaled_groups(scale)
    maps = {}
    for name, columns in groups.items():
        if name in GROUPS and len(columns) > len(GROUPS[name]):
            mix = rng.normal(size=(len(GROUPS[name]), len(columns) - len(GROUPS[name])))
            maps[name] = (name, mix / np.linalg.norm(mix, axis=0))
        elif name not in GROUPS:
            source = name.rstrip("0123456789")
            maps[name] = (source, np.linalg.qr(rng.normal(size=(len(groups[source]),) * 2))[0])
    return maps


def _widen(tables: dict[str, Table], maps: dict, groups: dict, rng: np.random.Generator) -> dict[str, Table]:
    """The stream tables with the columns of the widened and copied groups appended."""
    values = {}
    for stream, table in tables.items():
        index = {c: i for i, c in enumerate(table.columns)}
        values.update({c: table.values[:, i] for c, i in index.items()})
    added = {s: [] for s in tables}
    for name, (source, matrix) in maps.items():
        inputs = GROUPS[source] if name == source else groups[source]
        new_columns = groups[name][len(GROUPS[name]):] if name == source else groups[name]
        mixed = np.column_stack([values[c] for c in inputs]) @ matrix
        mixed += rng.normal(size=mixed.shape) * 0.1 * (mixed.std(axis=0) + 1e-3)
        mixed = np.round(mixed, DECIMALS)
        values.update(zip(new_columns, mixed.T))
        stream = "hand" if source in HAND_GROUPS else "arm"
        added[stream] += list(new_columns)
    return {
        s: Table(t.columns + tuple(added[s]), np.column_stack([t.values] + [values[c] for c in added[s]]), t.time, t.labels)
        if added[s] else t
        for s, t in tables.items()
    }


def _simulate_recording(rng: np.random.Generator, location: _Location, home: np.ndarray, duration_scale: float = 1.0):
    seconds = duration_scale * SEGMENT_SECONDS * location.speed * np.exp(rng.normal(0, 0.2, size=len(SEGMENT_SECONDS)))
    bounds = np.concatenate([[0.0], np.cumsum(seconds)])
    duration = bounds[-1]
    t_arm = np.arange(int(duration * ARM_RATE_HZ)) / ARM_RATE_HZ
    t_hand = np.arange(int(duration * HAND_RATE_HZ)) / HAND_RATE_HZ
    contact_onsets = bounds[[3, 8]]

    wrist_drift = _smooth_random(rng, 6, 1.0)
    wrist_regimes = _regimes(rng, duration, 6, 1.5)
    torque_drift = _smooth_random(rng, 7, 0.3)
    finger_drift = _smooth_random(rng, 5, 0.3)
    finger_regimes = _regimes(rng, duration, 5, 0.8)
    grip = np.exp(rng.normal(0, 1.0))  # wildly varying grip force between repetitions
    grip_lag = rng.uniform(0, 4.0)

    # Arm stream.
    w = _state_weights(t_arm, bounds)
    n = len(t_arm)
    shoulder_force = w @ _SF @ location.shoulder_rotation.T + rng.normal(0, 1.5, (n, 3))
    shoulder_moment = w @ _SM @ location.shoulder_rotation.T + rng.normal(0, 1.2, (n, 3))
    tug = w[:, 5:6] * np.array([0.0, 0.0, -1.5, 0.0, 0.4, 0.0])  # a hint of the task in AF/AM
    wrist = (
        location.wrist_offset
        + wrist_drift(t_arm)
        + wrist_regimes(t_arm)
        + tug
        + 0.6 * rng.standard_t(3, size=(n, 6))
        + _glitches(rng, t_arm, contact_onsets, 6, 4.0)
    )
    progress = _progress(t_arm, bounds)[:, None]
    posture = home + progress * (location.target_posture - home) + rng.normal(0, 0.01, (n, 7))
    gravity = np.array([6.0, 14.0, 3.0, 9.0, 1.5, 2.5, 0.8])
    torques = gravity * np.sin(posture + 0.3) + torque_drift(t_arm) + 0.15 * rng.standard_t(3, (n, 7))
    pose = _hand_pose(posture)
    orbit = posture[:, 4:5] + posture[:, 6:7]
    arm = np.hstack(
        [
            pose.reshape(n, 16), orbit,
            (pose + rng.normal(0, 0.002, pose.shape)).reshape(n, 16),
            np.hstack([orbit] * 3) + rng.normal(0, 0.002, (n, 3)),
            wrist, shoulder_force, shoulder_moment, posture, torques,
        ]
    )  # fmt: skip
    labels = SEGMENT_STATES[np.searchsorted(bounds[1:-1], t_arm, side="right")] + 1

    # Hand stream.
    w = _state_weights(t_hand, bounds)
    m = len(t_hand)
    contact = w[:, 3:].sum(axis=1, keepdims=True)
    tactile = np.clip(
        0.3 + w @ _tactile_prototypes() + rng.normal(0, 0.3, (m, 19)) * (1.0 + 0.5 * contact),
        0.0, None,
    )  # fmt: skip
    lagged = _state_weights(t_hand - grip_lag, bounds)[:, 3:].sum(axis=1, keepdims=True)
    finger_force = (
        grip * 5.0 * lagged * rng.uniform(0.5, 1.5, 5)
        + finger_drift(t_hand)
        + finger_regimes(t_hand)
        + 0.3 * rng.standard_t(3, (m, 5))
        + _glitches(rng, t_hand, contact_onsets, 5, 3.0)
    )
    closure = (w @ np.array([0.0, 0.0, 0.2, 0.7, 1.0, 1.0]))[:, None]
    finger_position = closure * np.linspace(0.4, 1.4, 12) + rng.normal(0, 0.01, (m, 12))
    finger_torque = closure * grip * np.linspace(0.2, 0.8, 12) + rng.normal(0, 0.05, (m, 12))
    hand = np.hstack([finger_force, finger_position, finger_torque, tactile])

    # k / 10**4 is correctly rounded, so every value has a short exact decimal form.
    arm_table = Table(ARM_COLUMNS, np.round(arm, DECIMALS), None, labels.astype(np.int64))
    hand_table = Table(HAND_COLUMNS, np.round(hand, DECIMALS), None, None)
    return arm_table, hand_table


def _hand_pose(posture: np.ndarray) -> np.ndarray:
    """A chest-to-hand homogeneous transform from a toy kinematic chain: (n, 4, 4)."""
    n = len(posture)
    yaw, pitch, roll = posture[:, 0] + posture[:, 4], posture[:, 1] + posture[:, 5], posture[:, 6]
    cy, sy, cp, sp, cr, sr = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch), np.cos(roll), np.sin(roll)
    pose = np.zeros((n, 4, 4))
    pose[:, 0] = np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr, 0.4 * np.cos(posture[:, 1])], 1)
    pose[:, 1] = np.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr, 0.4 * np.sin(posture[:, 0])], 1)
    pose[:, 2] = np.stack([-sp, cp * sr, cp * cr, 0.3 * np.sin(posture[:, 3])], 1)
    pose[:, 3, 3] = 1.0
    return pose


def simulate_tables(seed: int = 0, scale: Scale = Scale()):
    """Per-recording stream tables: [(name, location, repetition, {"arm": Table, "hand": Table})]."""
    scale.check()
    rng = np.random.default_rng(seed)
    home = np.array([0.0, -0.2, 0.0, 1.2, 0.0, 0.3, 0.0])
    locations = [
        _Location(
            target_posture=home + rng.normal(0, 0.5, 7),
            shoulder_rotation=_rotation(rng, 0.15),
            wrist_offset=rng.normal(0, 4.0, 6),
            speed=float(np.exp(rng.normal(0, 0.1))),
        )
        for _ in range(max(N_LOCATIONS, scale.locations))
    ]
    maps, groups = _widening(seed, scale), scaled_groups(scale)
    recordings = []
    for index in range(scale.recordings):
        loc_index, rep = index // N_REPETITIONS + 1, index % N_REPETITIONS + 1
        arm, hand = _simulate_recording(rng, locations[loc_index - 1], home, scale.duration)
        tables = _widen({"arm": arm, "hand": hand}, maps, groups, rng) if maps else {"arm": arm, "hand": hand}
        recordings.append((f"loc{loc_index}_rep{rep}", loc_index, rep, tables))
    return recordings


def _dataset_toml(seed: int, recordings, scale: Scale = Scale()) -> dict:
    groups = scaled_groups(scale)
    source = f"evoskill simulate --seed {seed}"
    if scale != Scale():
        source += (f" --recordings {scale.recordings} --duration-scale {scale.duration:g}"
                   f" --channels-scale {scale.channels:g} --groups {scale.groups}")
    return {
        "name": "robonaut-sim",
        "description": (
            "Simulated Robonaut reach-and-grasp: 9 locations x 5 repetitions, arm stream 62 "
            "channels at 10 Hz, hand stream 48 channels at 31.25 Hz; label = true qualitative "
            "state (1..6, visit order 1,2,3,4,5,6,5,4,3,2,1). Informative groups: SF, SM, T."
            + ("" if scale == Scale() else (
                f" Scaled: {scale.recordings} recordings, {sum(map(len, groups.values()))} grouped "
                f"channels in {len(groups)} groups (copies of SF, SM and T are informative too)."))
        ),
        "source": source,
        "license": "CC0-1.0",
        "align_to": "arm",
        "streams": {"arm": {"rate_hz": ARM_RATE_HZ}, "hand": {"rate_hz": HAND_RATE_HZ}},
        "groups": {name: list(cols) for name, cols in groups.items()},
        "preprocess": {
            "unit_vector": [g for g in groups if g.rstrip("0123456789") in ("AF", "AM", "SF", "SM")],
            "smoothing_window": 5,
        },
        "recordings": [
            {
                "files": {s: f"recordings/{name}_{s}.csv" for s in streams},
                "location": loc,
                "repetition": rep,
            }
            for name, loc, rep, streams in recordings
        ],
    }


def robonaut_dataset(seed: int = 0, scale: Scale = Scale()) -> Dataset:
    """The simulated dataset in memory, exactly as ``load_dataset`` reads its written folder."""
    tables = simulate_tables(seed, scale)
    doc = _dataset_toml(seed, tables, scale)
    rates = {"arm": ARM_RATE_HZ, "hand": HAND_RATE_HZ}
    recordings = [
        assemble_recording(name, loc, rep, streams, rates, doc["align_to"], {s: f"{name}_{s}" for s in streams})
        for name, loc, rep, streams in tables
    ]
    metadata = {k: doc[k] for k in ("name", "description", "source", "license")}
    groups = {g: tuple(c) for g, c in doc["groups"].items()}
    preprocess = preprocess_settings(doc["preprocess"], groups, "builtin:robonaut")
    return finish_dataset(doc["name"], groups, recordings, preprocess, metadata)


def write_robonaut(out_dir: str | os.PathLike, seed: int = 0, overwrite: bool = False, scale: Scale = Scale()) -> Path:
    """Write the simulated dataset as a dataset folder (``evoskill simulate``)."""
    tables = simulate_tables(seed, scale)

    def fill(folder: Path) -> None:
        (folder / "recordings").mkdir()
        for name, _, _, streams in tables:
            for stream, table in streams.items():
                write_table(folder / f"recordings/{name}_{stream}.csv", table)
        (folder / "dataset.toml").write_text(tomli_w.dumps(_dataset_toml(seed, tables, scale)), encoding="utf-8")

    return write_folder(out_dir, fill, overwrite)
