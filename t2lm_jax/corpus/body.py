"""Procedural human motion on the 22-joint skeleton: bodies, pose tracks, and turning them into joints.

A generator writes a `PoseTrack`: anatomical joint angles per frame, the heading (yaw) of the body,
which feet are planted, and any extra lift (flight). `realize` turns it into world joint positions:
forward kinematics of a natural rest pose, then the root is moved so that planted feet stay exactly
where they are (no foot sliding), and raised so that the lowest foot point touches the floor (no
ground penetration). Chaining actions is concatenating tracks with a blended overlap (`chain`); the
root path stays continuous because it is integrated from the feet.

Axes: x is the body's left, y up, z forward (HumanML3D's). Heading psi turns the body to the left
(counter-clockwise seen from above); forward is (sin psi, 0, cos psi). Angles in radians.

Joint angles are stored as Euler angles [T, 22, 3] (about x, y, z) composed as R = Rz @ Rx @ Ry and
linearly blendable. Use the named setters (`hip_flex`, `shoulder_abduct`, ...) rather than raw
angles: they hold the sign conventions per side. numpy throughout (per-sample Python logic; jax
would compile for every clip length).
"""

from __future__ import annotations

import dataclasses
from typing import Optional, Sequence

import numpy as np

from t2lm_jax.motion.skeleton import T2M_SKELETON

FPS = 20
NUM_JOINTS = 22
PARENTS = np.array(T2M_SKELETON.parents)

# Joint indices (HumanML3D / SMPL body order).
PELVIS, L_HIP, R_HIP, SPINE1, L_KNEE, R_KNEE, SPINE2, L_ANKLE, R_ANKLE, SPINE3, L_FOOT, R_FOOT = range(12)
NECK, L_COLLAR, R_COLLAR, HEAD, L_SHOULDER, R_SHOULDER, L_ELBOW, R_ELBOW, L_WRIST, R_WRIST = range(12, 22)
SIDES = ("left", "right")
_HIP = {"left": L_HIP, "right": R_HIP}
_KNEE = {"left": L_KNEE, "right": R_KNEE}
_ANKLE = {"left": L_ANKLE, "right": R_ANKLE}
_COLLAR = {"left": L_COLLAR, "right": R_COLLAR}
_SHOULDER = {"left": L_SHOULDER, "right": R_SHOULDER}
_ELBOW = {"left": L_ELBOW, "right": R_ELBOW}
FOOT_POINTS = {"left": (L_ANKLE, L_FOOT), "right": (R_ANKLE, R_FOOT)}


def _unit(v):
    v = np.asarray(v, np.float64)
    return v / np.linalg.norm(v)


# Natural standing rest pose: directions of each joint from its parent (x left, y up, z forward).
_REST_DIRECTIONS = np.array([
    [0, 0, 0],                      # pelvis
    _unit([0.6, -0.8, -0.05]),      # left hip
    _unit([-0.6, -0.8, -0.05]),     # right hip
    _unit([0, 1, -0.12]),           # spine1
    [0, -1, 0], [0, -1, 0],         # knees
    _unit([0, 1, 0.05]),            # spine2
    _unit([0, -1, -0.04]), _unit([0, -1, -0.04]),  # ankles
    _unit([0, 1, 0.08]),            # spine3
    _unit([0, -0.45, 0.9]), _unit([0, -0.45, 0.9]),  # feet (toes)
    _unit([0, 1, 0.15]),            # neck
    _unit([0.5, 0.86, 0.0]),        # left collar
    _unit([-0.5, 0.86, 0.0]),       # right collar
    _unit([0, 1, 0.25]),            # head
    _unit([1, -0.12, 0]), _unit([-1, -0.12, 0]),    # shoulders
    _unit([0.1, -1, 0]), _unit([-0.1, -1, 0]),      # elbows (arms hang, slightly out)
    _unit([0.02, -1, 0.08]), _unit([-0.02, -1, 0.08]),  # wrists
])
_MIRROR = np.array(T2M_SKELETON.mirror_map)


@dataclasses.dataclass(frozen=True)
class Body:
    """Bone lengths [22] (joint to parent, metres) and rest offsets [22, 3] of one person."""

    bone_lengths: np.ndarray

    @property
    def rest_offsets(self) -> np.ndarray:
        return _REST_DIRECTIONS * self.bone_lengths[:, None]

    @property
    def leg_length(self) -> float:
        return float(self.bone_lengths[[L_KNEE, L_ANKLE]].sum())

    @classmethod
    def sample(cls, rng: np.random.Generator, scale_range=(0.88, 1.12), jitter: float = 0.06) -> "Body":
        """HumanML3D's target bone lengths x an overall scale x symmetric per-bone variation."""
        lengths = np.asarray(T2M_SKELETON.target_bone_lengths, np.float64)
        lengths = (lengths + lengths[_MIRROR]) / 2  # a left-right symmetric person
        per_bone = rng.uniform(1 - jitter, 1 + jitter, NUM_JOINTS)
        per_bone = np.sqrt(per_bone * per_bone[_MIRROR])
        return cls(lengths * per_bone * rng.uniform(*scale_range))

    @classmethod
    def standard(cls) -> "Body":
        lengths = np.asarray(T2M_SKELETON.target_bone_lengths, np.float64)
        return cls((lengths + lengths[_MIRROR]) / 2)


@dataclasses.dataclass
class PoseTrack:
    """Everything a generator decides, per frame (T frames at 20 fps).

    angles: [T, 22, 3] Euler angles (x, y, z) of each joint's local rotation (see module docstring).
    heading: [T] body yaw (radians, left positive).
    planted: [T, 2] 1 where the left / right foot is planted (kept fixed on the floor).
    lift: [T] metres added to the root height (flight phases of jumps, runs, hops).
    free_velocity: [T, 2] body-frame (left, forward) root velocity in m/s used on frames where no
      foot is planted; NaN means "keep the last velocity".
    """

    angles: np.ndarray
    heading: np.ndarray
    planted: np.ndarray
    lift: np.ndarray
    free_velocity: np.ndarray

    @classmethod
    def standing(cls, num_frames: int, heading: float = 0.0) -> "PoseTrack":
        return cls(
            angles=np.zeros((num_frames, NUM_JOINTS, 3)),
            heading=np.full(num_frames, float(heading)),
            planted=np.ones((num_frames, 2)),
            lift=np.zeros(num_frames),
            free_velocity=np.full((num_frames, 2), np.nan),
        )

    @property
    def num_frames(self) -> int:
        return int(self.angles.shape[0])

    def held_to(self, num_frames: int) -> "PoseTrack":
        """This track extended to at least `num_frames` by holding its last frame (standing still)."""
        extra = num_frames - self.num_frames
        if extra <= 0:
            return self
        hold = lambda values: np.concatenate([values, np.repeat(values[-1:], extra, axis=0)])
        free = np.concatenate([self.free_velocity, np.full((extra, 2), np.nan)])
        return PoseTrack(hold(self.angles), hold(self.heading), hold(self.planted), hold(self.lift), free)

    def copy(self) -> "PoseTrack":
        return PoseTrack(*(np.array(getattr(self, f.name)) for f in dataclasses.fields(self)))

    # --- named joint-angle setters (add to what is there; `t` selects frames, default all) ---
    def _add(self, joint: int, axis: int, value, t=slice(None)):
        self.angles[t, joint, axis] += value

    def hip_flex(self, side: str, value, t=slice(None)):
        """Thigh forward (positive) / backward."""
        self._add(_HIP[side], 0, -np.asarray(value), t)

    def hip_abduct(self, side: str, value, t=slice(None)):
        """Leg out to its own side (positive)."""
        self._add(_HIP[side], 2, np.asarray(value) * (1 if side == "left" else -1), t)

    def hip_twist(self, side: str, value, t=slice(None)):
        """Leg turned outward (positive)."""
        self._add(_HIP[side], 1, np.asarray(value) * (1 if side == "left" else -1), t)

    def knee_flex(self, side: str, value, t=slice(None)):
        """Knee bend (positive; the shin swings back)."""
        self._add(_KNEE[side], 0, np.asarray(value), t)

    def ankle_flex(self, side: str, value, t=slice(None)):
        """Toes up (positive, dorsiflexion) / pointed (negative)."""
        self._add(_ANKLE[side], 0, -np.asarray(value), t)

    def pelvis_tilt(self, value, t=slice(None)):
        """Whole body pitched forward (positive) about the pelvis."""
        self._add(PELVIS, 0, np.asarray(value), t)

    def pelvis_roll(self, value, t=slice(None)):
        """Whole body rolled to its left (positive) about the pelvis."""
        self._add(PELVIS, 2, -np.asarray(value), t)

    def spine_flex(self, value, t=slice(None)):
        """Trunk bends forward (positive), spread over the three spine joints."""
        for joint in (SPINE1, SPINE2, SPINE3):
            self._add(joint, 0, np.asarray(value) / 3, t)

    def spine_side(self, value, t=slice(None)):
        """Trunk bends to its left (positive)."""
        for joint in (SPINE1, SPINE2, SPINE3):
            self._add(joint, 2, -np.asarray(value) / 3, t)

    def spine_twist(self, value, t=slice(None)):
        """Upper body turns to its left (positive)."""
        for joint in (SPINE1, SPINE2, SPINE3):
            self._add(joint, 1, np.asarray(value) / 3, t)

    def neck_flex(self, value, t=slice(None)):
        """Head nods forward (positive)."""
        self._add(NECK, 0, np.asarray(value), t)

    def neck_twist(self, value, t=slice(None)):
        """Head turns to its left (positive)."""
        self._add(NECK, 1, np.asarray(value), t)

    def collar_raise(self, side: str, value, t=slice(None)):
        """Shoulder girdle up (positive, shrug)."""
        self._add(_COLLAR[side], 2, np.asarray(value) * (1 if side == "left" else -1), t)

    def shoulder_flex(self, side: str, value, t=slice(None)):
        """Arm forward and up (positive; pi/2 points forward, pi straight up)."""
        self._add(_SHOULDER[side], 0, -np.asarray(value), t)

    def shoulder_abduct(self, side: str, value, t=slice(None)):
        """Arm out to its side and up (positive; pi/2 horizontal, pi straight up)."""
        self._add(_SHOULDER[side], 2, np.asarray(value) * (1 if side == "left" else -1), t)

    def shoulder_twist(self, side: str, value, t=slice(None)):
        """Upper arm rotated outward (positive)."""
        self._add(_SHOULDER[side], 1, np.asarray(value) * (1 if side == "left" else -1), t)

    def elbow_flex(self, side: str, value, t=slice(None)):
        """Elbow bend (positive; the forearm swings forward/up from a hanging arm)."""
        self._add(_ELBOW[side], 0, -np.asarray(value), t)


def euler_matrices(angles: np.ndarray) -> np.ndarray:
    """[..., 3] Euler (x, y, z) -> [..., 3, 3] as Rz @ Rx @ Ry."""
    cx, cy, cz = np.cos(angles[..., 0]), np.cos(angles[..., 1]), np.cos(angles[..., 2])
    sx, sy, sz = np.sin(angles[..., 0]), np.sin(angles[..., 1]), np.sin(angles[..., 2])
    one, zero = np.ones_like(cx), np.zeros_like(cx)
    rx = np.stack([one, zero, zero, zero, cx, -sx, zero, sx, cx], -1).reshape(angles.shape[:-1] + (3, 3))
    ry = np.stack([cy, zero, sy, zero, one, zero, -sy, zero, cy], -1).reshape(angles.shape[:-1] + (3, 3))
    rz = np.stack([cz, -sz, zero, sz, cz, zero, zero, zero, one], -1).reshape(angles.shape[:-1] + (3, 3))
    return rz @ rx @ ry


def body_frame_pose(track: PoseTrack, body: Body) -> tuple[np.ndarray, np.ndarray]:
    """([T, 22, 3, 3] world rotations, [T, 22, 3] joint positions) with the pelvis at the origin, heading
    applied."""
    local = euler_matrices(track.angles)
    heading = euler_matrices(np.stack([np.zeros_like(track.heading), track.heading,
                                        np.zeros_like(track.heading)], -1))
    offsets = body.rest_offsets
    world_rot = np.zeros_like(local)
    positions = np.zeros(track.angles.shape)
    world_rot[:, 0] = heading @ local[:, 0]
    for joint in range(1, NUM_JOINTS):  # parents come before children in this order
        parent = PARENTS[joint]
        world_rot[:, joint] = world_rot[:, parent] @ local[:, joint]
        positions[:, joint] = positions[:, parent] + world_rot[:, parent] @ offsets[joint]
    return world_rot, positions


def body_frame_joints(track: PoseTrack, body: Body) -> np.ndarray:
    """[T, 22, 3] joint positions with the pelvis at the origin, heading applied."""
    return body_frame_pose(track, body)[1]


def realize(track: PoseTrack, body: Body, start_xz=(0.0, 0.0)) -> np.ndarray:
    """World joint positions [T, 22, 3] (metres, Y up) of a pose track.

    Root xz is integrated so that every foot planted on two consecutive frames keeps its
    position exactly (the mean over planted feet); with no planted foot the free velocity (or the
    last velocity) carries the body. Root y puts the lowest foot point on the floor, plus `lift`.
    """
    relative = body_frame_joints(track, body)
    num_frames = track.num_frames
    root = np.zeros((num_frames, 3))
    root[0, [0, 2]] = start_xz
    velocity = np.zeros(2)  # world xz, metres per frame
    for t in range(1, num_frames):
        steps = []
        for index, side in enumerate(SIDES):
            if track.planted[t, index] > 0.5 and track.planted[t - 1, index] > 0.5:
                points = list(FOOT_POINTS[side])
                steps.append((relative[t - 1, points] - relative[t, points]).mean(axis=0)[[0, 2]])
        if steps:
            velocity = np.mean(steps, axis=0)
        elif not np.any(np.isnan(track.free_velocity[t])):
            left, forward = track.free_velocity[t] / FPS
            psi = track.heading[t]
            velocity = np.array([left * np.cos(psi) + forward * np.sin(psi), -left * np.sin(psi) + forward * np.cos(psi)])
        root[t, [0, 2]] = root[t - 1, [0, 2]] + velocity
    foot_points = [p for side in SIDES for p in FOOT_POINTS[side]]
    root[:, 1] = -relative[:, foot_points, 1].min(axis=1) + track.lift
    return relative + root[:, None, :]


def chain(tracks: Sequence[PoseTrack], blend_frames: int = 10) -> tuple[PoseTrack, list[int]]:
    """Concatenates tracks, blending each junction over `blend_frames` (smoothstep on angles).

    Each later track's heading is offset to continue from where the previous one ended. Returns
    the chained track and the frame index where each track starts in it.
    """
    result = tracks[0].copy()
    starts = [0]
    for track in tracks[1:]:
        track = track.copy()
        track.heading = track.heading - track.heading[0] + result.heading[-1]
        overlap = min(blend_frames, result.num_frames - 1, track.num_frames - 1)
        weight = smoothstep(np.linspace(0, 1, overlap + 2)[1:-1])[:, None, None]
        head = result.angles[-overlap:]
        track.angles[:overlap] = head * (1 - weight) + track.angles[:overlap] * weight
        cut = result.num_frames - overlap
        starts.append(cut)
        result = PoseTrack(
            angles=np.concatenate([result.angles[:cut], track.angles]),
            heading=np.concatenate([result.heading[:cut], track.heading]),
            planted=np.concatenate([result.planted[:cut], np.minimum(track.planted[:overlap], result.planted[cut:]), track.planted[overlap:]]),
            lift=np.concatenate([result.lift[:cut], track.lift]),
            free_velocity=np.concatenate([result.free_velocity[:cut], track.free_velocity]),
        )
    return result, starts


# --- timing helpers -------------------------------------------------------------------------------


def smoothstep(x):
    """0 -> 1 with zero slope at both ends (3x^2 - 2x^3), clipped to [0, 1]."""
    x = np.clip(np.asarray(x, np.float64), 0.0, 1.0)
    return x * x * (3 - 2 * x)


def envelope(num_frames: int, ramp_in: int, ramp_out: Optional[int] = None) -> np.ndarray:
    """[T] 0 -> 1 -> 0 with smooth ramps of the given lengths (frames): start and stop gently."""
    ramp_out = ramp_in if ramp_out is None else ramp_out
    t = np.arange(num_frames, dtype=np.float64)
    rise = smoothstep(t / max(ramp_in, 1))
    fall = smoothstep((num_frames - 1 - t) / max(ramp_out, 1))
    return np.minimum(rise, fall)


def bump(num_frames: int, start: int, peak: int, end: int) -> np.ndarray:
    """[T] 0 before `start`, smooth rise to 1 at `peak`, smooth fall to 0 at `end`."""
    t = np.arange(num_frames, dtype=np.float64)
    rise = smoothstep((t - start) / max(peak - start, 1))
    fall = smoothstep((end - t) / max(end - peak, 1))
    return np.where(t <= peak, rise, fall)


@dataclasses.dataclass
class ActionSample:
    """One generated action: its pose track, its family name and the parameters captions describe.

    `params` holds only JSON-serialisable values (str, int, float, bool, None); every family
    documents its keys in its generator's docstring.
    """

    family: str
    params: dict
    track: PoseTrack
