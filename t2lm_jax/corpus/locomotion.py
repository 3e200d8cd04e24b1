"""Locomotion families of the starter corpus: walk, walk_sideways, run, jump, turn, side_step, hop.

How a clip is made. A family plans the motion in the world: the pelvis path (x, z) and heading,
pelvis angles (rotation, obliquity, tilt), and for each foot a list of stances (`_Stance`: where the
foot stands flat, when it lands and leaves, its heel/toe rocker at landing and push-off, a knee
target for the stance leg). `_build` then
  1. derives the pelvis height from the stance-leg geometry (the leg with its target knee angle
     under the hip: the inverted-pendulum bob of walking arises here), or takes a given curve;
     gaps without a flat foot are filled linearly or with a ballistic parabola (g = 9.81), and the
     height is clamped so that every flat foot stays reachable;
  2. solves the heel rise of toe-pivoting feet so that the leg reaches the fixed toe;
  3. fills swing-foot paths between stances (cubic Hermite, velocity continuous with the rockers,
     with floor clearance);
  4. solves the legs analytically (hip Rz.Rx.Ry, knee flexion, ankle from the foot orientation).
Feet are `planted` where they stand flat (both foot points fixed); `free_velocity` and `lift` carry
the planned pelvis on every other frame, so `realize` reproduces the plan exactly. Arms swing with
the opposite hip, the trunk counter-rotates the pelvis.

Gait numbers used (adult, 20 fps): walking cadence 88-130 steps/min, speed 0.65-1.8 m/s, stance
~60 % of the cycle (double support ~10 % each side), heel strike with the foot ~15 deg toe-up, heel
rise in terminal stance, swing knee ~60 deg; running cadence 150-195, stance 28-38 % of the cycle
with flight phases, stance knee ~40 deg, swing knee ~90-120 deg, trunk lean 5-12 deg.
Backward walking is forward walking played in reverse (kinematically close to true backward gait).
"""

from __future__ import annotations

import dataclasses
from typing import Callable, Optional

import numpy as np
from scipy.ndimage import gaussian_filter1d

from t2lm_jax.corpus.body import (
    FOOT_POINTS,
    FPS,
    L_ANKLE,
    L_HIP,
    L_KNEE,
    PELVIS,
    R_ANKLE,
    R_HIP,
    R_KNEE,
    SIDES,
    ActionSample,
    Body,
    PoseTrack,
    _euler_matrices,
    body_frame_joints,
    smoothstep,
)

GRAVITY = 9.81
MAX_FRAMES = 196
MIN_FRAMES = 41  # features have T - 1 frames; HumanML3D's reader keeps 40 or more
SWING, FLAT, TOE, HEEL = 0, 1, 2, 3
_SIGN = {"left": 1.0, "right": -1.0}
_LEG_JOINTS = {"left": (L_HIP, L_KNEE, L_ANKLE), "right": (R_HIP, R_KNEE, R_ANKLE)}
_STAND_KNEE = 0.06  # rad: a relaxed standing knee
_KNEE_MIN = 0.03  # the straightest knee the solver allows


# --- small geometry helpers -----------------------------------------------------------------------


def _rx(a):
    a = np.asarray(a, np.float64)
    c, s, o, z = np.cos(a), np.sin(a), np.ones_like(a), np.zeros_like(a)
    return np.stack([o, z, z, z, c, -s, z, s, c], -1).reshape(a.shape + (3, 3))


def _ry(a):
    a = np.asarray(a, np.float64)
    c, s, o, z = np.cos(a), np.sin(a), np.ones_like(a), np.zeros_like(a)
    return np.stack([c, z, s, z, o, z, -s, z, c], -1).reshape(a.shape + (3, 3))


def _to_euler(matrix):
    """Inverse of body's Euler convention R = Rz @ Rx @ Ry: [..., 3, 3] -> [..., 3] (x, y, z)."""
    x = np.arcsin(np.clip(matrix[..., 2, 1], -1.0, 1.0))
    y = np.arctan2(-matrix[..., 2, 0], matrix[..., 2, 2])
    z = np.arctan2(-matrix[..., 0, 1], matrix[..., 1, 1])
    return np.stack([x, y, z], -1)


def _wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def _apply(matrix, vector):
    return np.einsum("...ij,...j->...i", matrix, vector)


def _hermite(tau, p0, v0, p1, v1, duration):
    """Cubic Hermite at tau in [0, 1] (broadcast over trailing dims); v0, v1 per unit of duration."""
    tau = np.asarray(tau, np.float64)
    t2, t3 = tau * tau, tau * tau * tau
    h00, h10, h01, h11 = 2 * t3 - 3 * t2 + 1, t3 - 2 * t2 + tau, -2 * t3 + 3 * t2, t3 - t2
    expand = (slice(None),) + (None,) * (np.ndim(p0))
    return (h00[expand] * p0 + h10[expand] * duration * v0 + h01[expand] * p1 + h11[expand] * duration * v1)


def _spline(num_frames: int, knots) -> np.ndarray:
    """[T] piecewise cubic Hermite through knots (frame, value, slope per frame); flat outside."""
    knots = sorted(knots, key=lambda k: k[0])
    t = np.arange(num_frames, dtype=np.float64)
    out = np.full(num_frames, float(knots[0][1]))
    for (ta, pa, va), (tb, pb, vb) in zip(knots[:-1], knots[1:]):
        inside = (t >= ta) & (t <= tb)
        if tb > ta and inside.any():
            out[inside] = _hermite((t[inside] - ta) / (tb - ta), np.float64(pa), np.float64(va),
                                   np.float64(pb), np.float64(vb), tb - ta)
    out[t > knots[-1][0]] = knots[-1][1]
    return out


def _skew_bump(tau, peak: float):
    """0 at tau = 0 and 1, maximum 1 at tau = peak (a normalised tau^p (1 - tau)^q)."""
    tau = np.clip(np.asarray(tau, np.float64), 0.0, 1.0)
    p, q = (2.0 * peak / (1 - peak), 2.0) if peak <= 0.5 else (2.0, 2.0 * (1 - peak) / peak)
    norm = peak ** p * (1 - peak) ** q
    return tau ** p * (1 - tau) ** q / norm


class _Leg:
    """Rest geometry of one leg of a body."""

    def __init__(self, body: Body, side: str):
        hip, knee, ankle = _LEG_JOINTS[side]
        offsets = body.rest_offsets
        self.side = side
        self.hip = offsets[hip]            # pelvis -> hip
        self.thigh = offsets[knee]         # hip -> knee (straight down)
        self.shin = offsets[ankle]         # knee -> ankle
        self.toe = offsets[ankle + 3]      # ankle -> toe joint (foot joints follow ankles by 3)
        self.l1 = float(np.linalg.norm(self.thigh))
        self.l2 = float(np.linalg.norm(self.shin))
        self.k0 = float(np.arctan2(-self.shin[2], -self.shin[1]))
        self.ankle_height = float(-self.toe[1])  # a flat foot: toe joint on the floor
        self.heel = np.array([0.0, self.toe[1], -0.3 * self.toe[2]])  # ankle -> heel contact point

    def reach(self, knee):
        """Hip-to-ankle distance with the knee flexed by `knee` (rad)."""
        return np.sqrt(self.l1 ** 2 + self.l2 ** 2 + 2 * self.l1 * self.l2 * np.cos(np.asarray(knee) + self.k0))

    def ankle(self, mode, flat_xz, yaw, pitch):
        """[T, 3] ankle positions of foot poses: FLAT / SWING at the flat pose, TOE pivoting about the
        toe joint, HEEL pivoting about the heel point (pitch > 0 lifts the heel)."""
        flat = np.stack([flat_xz[:, 0], np.full(len(yaw), self.ankle_height), flat_xz[:, 1]], -1)
        yaw_m, foot_m = _ry(yaw), _ry(yaw) @ _rx(pitch)
        toe_pivot = flat + _apply(yaw_m, self.toe) - _apply(foot_m, self.toe)
        heel_pivot = flat + _apply(yaw_m, self.heel) - _apply(foot_m, self.heel)
        mode = np.asarray(mode)[:, None]
        return np.where(mode == TOE, toe_pivot, np.where(mode == HEEL, heel_pivot, flat))

    def points_y(self, ankle, yaw, pitch):
        """Heights of the toe joint and heel point of feet with the given ankle and orientation."""
        foot_m = _ry(yaw) @ _rx(pitch)
        return ankle[:, 1] + _apply(foot_m, self.toe)[:, 1], ankle[:, 1] + _apply(foot_m, self.heel)[:, 1]

    def solve(self, pelvis_rot, hip, ankle, foot_rot, twist):
        """Analytic IK: local Euler angles of hip [T, 3], knee [T] and ankle [T, 3].

        The hip is Rz(abduction) Rx(flexion) Ry(twist) with the twist given; unreachable targets are
        approached along the same direction with the knee at its straightest.
        """
        d = _apply(np.swapaxes(pelvis_rot, -1, -2), ankle - hip)
        dist = np.linalg.norm(d, axis=-1)
        longest = float(self.reach(_KNEE_MIN))
        dist_c = np.clip(dist, 0.2 * longest, longest)
        d = d * (dist_c / np.maximum(dist, 1e-9))[:, None]
        cos_k = (dist_c ** 2 - self.l1 ** 2 - self.l2 ** 2) / (2 * self.l1 * self.l2)
        knee = np.arccos(np.clip(cos_k, -1.0, 1.0)) - self.k0
        leg = self.thigh[None] + _apply(_rx(knee), self.shin)
        w = _apply(_ry(twist), leg)
        r = np.hypot(w[:, 1], w[:, 2])
        beta = np.arctan2(w[:, 2], w[:, 1])
        s = np.arcsin(np.clip(d[:, 2] / np.maximum(r, 1e-9), -1.0, 1.0))
        best_f, best_a = None, None
        for f in (_wrap(s - beta), _wrap(np.pi - s - beta)):
            y_, x_ = w[:, 1] * np.cos(f) - w[:, 2] * np.sin(f), w[:, 0]
            a = _wrap(np.arctan2(d[:, 1], d[:, 0]) - np.arctan2(y_, x_))
            if best_f is None:
                best_f, best_a = f, a
            else:
                take = np.abs(a) < np.abs(best_a)
                best_f, best_a = np.where(take, f, best_f), np.where(take, a, best_a)
        hip_angles = np.stack([best_f, twist, best_a], -1)
        shin_rot = pelvis_rot @ _euler_matrices(hip_angles) @ _rx(knee)
        ankle_angles = _to_euler(np.swapaxes(shin_rot, -1, -2) @ foot_rot)
        return hip_angles, knee, ankle_angles


# --- the plan ---------------------------------------------------------------------------------


@dataclasses.dataclass
class _Stance:
    """One foot contact: frames land..off (inclusive) at the flat ankle position (x, z) and yaw.

    land_frames/land_pitch: rocker after touch-down (pitch -> 0; < 0 heel first, > 0 toe first).
    push_frames/push_pitch: rocker before lift-off (pitch 0 -> push_pitch; > 0 heel rise).
    knee: frame -> target stance knee flexion (rad), used for the pelvis height.
    """

    land: int
    off: int
    x: float
    z: float
    yaw: float
    land_frames: int = 0
    land_pitch: float = 0.0
    push_frames: int = 0
    push_pitch: float = 0.0
    knee: Optional[Callable[[np.ndarray], np.ndarray]] = None


@dataclasses.dataclass
class _Swing:
    """Shape of the swings of one foot: extra ankle height (m) peaking at `peak` of the swing,
    minimum toe clearance (m), an optional body-relative hold (hop): rel [T, 3] ankle position from
    the pelvis in the heading frame, weight [T] in [0, 1], pitch [T]."""

    height: float = 0.04
    peak: float = 0.4
    clearance: float = 0.015
    hold_rel: Optional[np.ndarray] = None
    hold_weight: Optional[np.ndarray] = None
    hold_pitch: Optional[np.ndarray] = None


@dataclasses.dataclass
class _Plan:
    root_xz: np.ndarray            # [T, 2] pelvis x, z (world)
    heading: np.ndarray            # [T]
    stances: dict                  # side -> list of _Stance (sorted, the first at frame 0, the last to T-1)
    pelvis_angles: np.ndarray      # [T, 3] local Euler of the pelvis
    swing: dict                    # side -> _Swing
    height: Optional[np.ndarray] = None   # explicit pelvis height (else from the stance legs)
    gap_fill: str = "linear"       # "linear" or "ballistic" where no foot is flat
    smooth: float = 1.0            # Gaussian sigma (frames) on the height
    twist_gain: float = 0.6        # share of the foot's yaw (relative to the pelvis) taken by the hip

    @property
    def num_frames(self) -> int:
        return len(self.heading)


def _contact_arrays(plan: _Plan, side: str):
    num_frames = plan.num_frames
    mode = np.full(num_frames, SWING)
    flat_xz = np.zeros((num_frames, 2))
    yaw = np.zeros(num_frames)
    pitch = np.zeros(num_frames)
    knee = np.full(num_frames, np.nan)
    t = np.arange(num_frames)
    for st in plan.stances[side]:
        frames = t[st.land: st.off + 1]
        mode[frames] = FLAT
        flat_xz[frames] = (st.x, st.z)
        yaw[frames] = st.yaw
        knee[frames] = st.knee(frames.astype(np.float64)) if st.knee is not None else _STAND_KNEE
        if st.land_frames > 0 and st.land_pitch != 0.0:
            rock = frames[frames < st.land + st.land_frames]
            mode[rock] = HEEL if st.land_pitch < 0 else TOE
            pitch[rock] = st.land_pitch * (1 - smoothstep((rock - st.land) / st.land_frames))
        if st.push_frames > 0 and st.push_pitch != 0.0:
            rock = frames[frames > st.off - st.push_frames]
            mode[rock] = TOE if st.push_pitch > 0 else HEEL
            pitch[rock] = st.push_pitch * ((rock - (st.off - st.push_frames)) / st.push_frames) ** 1.3
    return mode, flat_xz, yaw, pitch, knee


def _fill_gaps(values, valid, airborne, kind: str):
    """Fills invalid frames linearly; with kind "ballistic", runs of airborne frames (no foot on the
    floor) follow a parabola under gravity between the frames around them."""
    out = np.array(values, np.float64)
    t = np.arange(len(out), dtype=np.float64)
    idx = np.flatnonzero(valid)
    out[~valid] = np.interp(t[~valid], idx, out[idx])
    if kind == "ballistic":
        grounded = np.flatnonzero(~airborne)
        for a, b in zip(grounded[:-1], grounded[1:]):
            if b - a > 1:
                tt = t[a + 1: b]
                out[a + 1: b] = (np.interp(tt, [a, b], [out[a], out[b]])
                                 + 0.5 * GRAVITY * (tt - a) * (b - tt) / FPS ** 2)
    return out


def _build(plan: _Plan, body: Body) -> tuple[PoseTrack, dict]:
    """Pose track of a plan (legs solved; the upper body is left to the family)."""
    num_frames = plan.num_frames
    legs = {side: _Leg(body, side) for side in SIDES}
    pelvis_rot = _ry(plan.heading) @ _euler_matrices(plan.pelvis_angles)
    hip_rel = {side: _apply(pelvis_rot, legs[side].hip) for side in SIDES}
    contact = {side: _contact_arrays(plan, side) for side in SIDES}

    def hip_xz(side):
        return plan.root_xz + hip_rel[side][:, [0, 2]]

    def height_for(side, ankle, knee):
        horizontal = np.linalg.norm(hip_xz(side) - ankle[:, [0, 2]], axis=-1)
        vertical = np.sqrt(np.maximum(legs[side].reach(knee) ** 2 - horizontal ** 2, 1e-4))
        return ankle[:, 1] + vertical - hip_rel[side][:, 1]

    # 1. pelvis height
    design = np.full(num_frames, np.inf)
    limit = np.full(num_frames, np.inf)
    for side in SIDES:
        mode, flat_xz, yaw, pitch, knee = contact[side]
        ankle = legs[side].ankle(mode, flat_xz, yaw, pitch)
        bearing = (mode == FLAT) | (mode == HEEL)
        design = np.where(bearing, np.minimum(design, height_for(side, ankle, np.nan_to_num(knee, nan=_STAND_KNEE))), design)
        limit = np.where(bearing, np.minimum(limit, height_for(side, ankle, _KNEE_MIN + 0.01)), limit)
    if plan.height is None:
        valid = np.isfinite(design)
        airborne = np.all([contact[side][0] == SWING for side in SIDES], axis=0)
        height = _fill_gaps(np.where(valid, design, 0.0), valid, airborne, plan.gap_fill)
    else:
        height = np.array(plan.height, np.float64)
    height = np.minimum(height, limit)
    if plan.smooth > 0:  # smooth, then round dips where the reach limit cuts in
        height = gaussian_filter1d(height, plan.smooth, mode="nearest")
        excess = np.maximum(height - limit, 0.0)
        frames = np.arange(num_frames)
        hits = np.flatnonzero(excess > 0)
        if hits.size:
            dips = excess[hits, None] * np.exp(-0.5 * ((frames[None] - hits[:, None]) / plan.smooth) ** 2)
            height = height - dips.max(axis=0)
        height = np.minimum(height, limit)
    root = np.stack([plan.root_xz[:, 0], height, plan.root_xz[:, 1]], -1)

    # 2. heel rise of toe-pivoting feet: at least what the leg needs to reach the toe
    feet = {}
    for side in SIDES:
        mode, flat_xz, yaw, pitch, knee = contact[side]
        leg = legs[side]
        hip = root + hip_rel[side]
        pivot = mode == TOE
        if pivot.any():
            longest = leg.reach(_KNEE_MIN + 0.03)
            lo, hi = pitch.copy(), np.full(num_frames, 1.35)

            def too_far(p):
                return np.linalg.norm(leg.ankle(mode, flat_xz, yaw, p) - hip, axis=-1) > longest

            need = pivot & too_far(lo)
            for _ in range(40):
                mid = 0.5 * (lo + hi)
                far = too_far(mid)
                lo = np.where(need & far, mid, lo)
                hi = np.where(need & ~far, mid, hi)
            pitch = np.where(need, hi, pitch)
        ankle = leg.ankle(mode, flat_xz, yaw, pitch)
        feet[side] = dict(mode=mode, ankle=ankle, yaw=yaw.copy(), pitch=pitch)

    # 3. swings between stances
    for side in SIDES:
        foot, leg, shape = feet[side], legs[side], plan.swing[side]
        stances = plan.stances[side]
        for prev, nxt in zip(stances[:-1], stances[1:]):
            a, b = prev.off, nxt.land
            if b - a < 2:
                continue
            frames = np.arange(a + 1, b)
            duration = b - a
            tau = (frames - a) / duration
            v0 = foot["ankle"][a] - foot["ankle"][a - 1] if a > prev.land else np.zeros(3)
            v1 = foot["ankle"][b + 1] - foot["ankle"][b] if b < nxt.off else np.zeros(3)
            ankle = _hermite(tau, foot["ankle"][a], v0, foot["ankle"][b], v1, 1.0)
            ankle[:, 1] += shape.height * _skew_bump(tau, shape.peak)
            r0 = foot["pitch"][a] - foot["pitch"][a - 1] if a > prev.land else 0.0
            r1 = foot["pitch"][b + 1] - foot["pitch"][b] if b < nxt.off else 0.0
            pitch = _hermite(tau, np.float64(foot["pitch"][a]), np.float64(r0), np.float64(foot["pitch"][b]),
                             np.float64(r1), 1.0)
            yaw0 = foot["yaw"][a]
            yaw = yaw0 + _wrap(foot["yaw"][b] - yaw0) * smoothstep(tau)
            if shape.hold_rel is not None:
                w = shape.hold_weight[frames][:, None]
                held = root[frames] + _apply(_ry(plan.heading[frames]), shape.hold_rel[frames])
                ankle = (1 - w) * ankle + w * held
                pitch = (1 - w[:, 0]) * pitch + w[:, 0] * shape.hold_pitch[frames]
            # floor clearance of the toe joint, heel point and ankle
            toe_y, heel_y = leg.points_y(ankle, yaw, pitch)
            lowest = np.minimum(np.minimum(toe_y, heel_y), ankle[:, 1])
            want = shape.clearance * np.sin(np.pi * tau)
            lift = np.sin(np.pi * tau)
            extra = np.max(np.maximum(want - lowest, 0.0) / np.maximum(lift, 1e-3))
            ankle[:, 1] += extra * lift
            foot["ankle"][frames], foot["pitch"][frames], foot["yaw"][frames] = ankle, pitch, yaw

    # 4. legs
    track = PoseTrack.standing(num_frames)
    track.heading = np.array(plan.heading, np.float64)
    track.angles[:, PELVIS] = plan.pelvis_angles
    for index, side in enumerate(SIDES):
        foot, leg = feet[side], legs[side]
        relative_yaw = _wrap(foot["yaw"] - plan.heading - plan.pelvis_angles[:, 1])
        twist = plan.twist_gain * relative_yaw
        hip_a, knee_a, ankle_a = leg.solve(pelvis_rot, root + hip_rel[side], foot["ankle"],
                                           _ry(foot["yaw"]) @ _rx(foot["pitch"]), twist)
        hip_j, knee_j, ankle_j = _LEG_JOINTS[side]
        track.angles[:, hip_j] = hip_a
        track.angles[:, knee_j, 0] = knee_a
        track.angles[:, ankle_j] = ankle_a
        track.planted[:, index] = (foot["mode"] == FLAT).astype(np.float64)
    _set_root_motion(track, body, root)
    return track, dict(root=root, feet=feet)


def _set_root_motion(track: PoseTrack, body: Body, root: np.ndarray):
    """`lift` and `free_velocity` that make `realize` put the pelvis at `root` [T, 3]."""
    relative = body_frame_joints(track, body)
    points = [p for side in SIDES for p in FOOT_POINTS[side]]
    track.lift = np.maximum(root[:, 1] + relative[:, points, 1].min(axis=1), 0.0)
    step = np.diff(root[:, [0, 2]], axis=0) * FPS
    step = np.concatenate([step[:1], step])
    psi = track.heading
    track.free_velocity = np.stack([step[:, 0] * np.cos(psi) - step[:, 1] * np.sin(psi),
                                    step[:, 0] * np.sin(psi) + step[:, 1] * np.cos(psi)], -1)


def _reverse(track: PoseTrack, body: Body, root: np.ndarray) -> tuple[PoseTrack, np.ndarray]:
    """The track played backwards, turned so that it starts at heading 0 (root rotated alike)."""
    out = PoseTrack(angles=track.angles[::-1].copy(), heading=track.heading[::-1].copy(),
                    planted=track.planted[::-1].copy(), lift=track.lift[::-1].copy(),
                    free_velocity=track.free_velocity.copy())
    root = root[::-1].copy()
    psi0 = out.heading[0]
    out.heading = out.heading - psi0
    c, s = np.cos(-psi0), np.sin(-psi0)
    x, z = root[:, 0] - root[0, 0], root[:, 2] - root[0, 2]
    root[:, 0], root[:, 2] = c * x + s * z, -s * x + c * z
    _set_root_motion(out, body, root)
    return out, root


# --- upper body -----------------------------------------------------------------------------------


def _hip_flexion(track: PoseTrack, side: str) -> np.ndarray:
    return -track.angles[:, L_HIP if side == "left" else R_HIP, 0]


def _arm_swing(track: PoseTrack, gain: float, elbow, elbow_gain: float = 0.4, abduct=0.08,
               delay: int = 1):
    """Arms swing opposite to the legs: each shoulder follows the other hip's flexion relative to its
    own (delayed a frame), the elbow bends more as the arm comes forward."""
    left_hip, right_hip = _hip_flexion(track, "left"), _hip_flexion(track, "right")
    difference = (right_hip - left_hip) / 2
    if delay:
        difference = np.concatenate([np.repeat(difference[:1], delay), difference[:-delay]])
    for side, sign in (("left", 1.0), ("right", -1.0)):
        flex = gain * sign * difference
        track.shoulder_flex(side, flex)
        track.shoulder_abduct(side, abduct)
        track.elbow_flex(side, elbow + elbow_gain * np.maximum(flex, 0.0))


def _trunk(track: PoseTrack, lean=0.0, counter: float = 1.0):
    """Trunk lean (rad, forward), the upper body turning against the pelvis rotation, head level."""
    track.spine_flex(lean)
    track.neck_flex(-0.5 * np.asarray(lean))
    track.spine_twist(-counter * track.angles[:, PELVIS, 1])
    track.spine_side(0.7 * track.angles[:, PELVIS, 2])  # undo most of the pelvic obliquity


# --- shared gait machinery ---------------------------------------------------------------------


def _scale(body: Body) -> float:
    return body.leg_length / 0.821


def _arc_heading(distance, total, path: str, turn_rad: float, sign: float, turn_window: float):
    """Heading as a function of arc length: constant curvature (circle) or a smooth turn centred on
    the path (its window `turn_window` metres long)."""
    if path == "circle":
        return sign * turn_rad * distance / max(total, 1e-6)
    if path == "turn":
        start = 0.5 * (total - turn_window)
        return sign * turn_rad * smoothstep((distance - start) / max(turn_window, 1e-6))
    return np.zeros_like(distance)


def _gait_plan(rng, body, *, step_frames, duty, speeds, lead, half_width, path="straight", sign=0.0,
               turn_rad=0.0, turn_steps=0.0, start_rest=10, end_rest=10, land, push, knee_load,
               knee_base=_STAND_KNEE, mid_frac=0.5, ankle_back=0.03, toe_out=0.07, ramp_steps=(1.8, 1.6),
               tail_share=0.35):
    """Alternating gait from standing to standing: per-step durations `step_frames[k]` (frames from
    the previous landing; k = 0: the first swing), `duty[k]` (stance share of the cycle) and mean
    speeds; the last step closes beside the other foot. land/push: (frames, pitch) per step.
    Returns the plan pieces (root path, heading, stances, gait phase) for the family to finish."""
    num_steps = len(step_frames)
    t0 = float(start_rest)
    landings = t0 + np.cumsum(step_frames)
    offs = []  # lift-off of the foot that landed at step k (the other one lands at k + 1)
    for k in range(num_steps):
        if k + 1 < num_steps - 1:
            stance = 2 * duty[k + 1] * step_frames[k + 1]
            offs.append(landings[k] + stance)
        else:
            offs.append(None)
    last = landings[-1] + end_rest + 4
    num_frames = int(np.ceil(last)) + 1
    t = np.arange(num_frames, dtype=np.float64)

    # root speed: the per-step speeds, ramped up over the first ~2 steps and down over the last ~1.5
    mean_step = float(np.mean(step_frames))
    speed = np.interp(t, landings, speeds)
    speed = gaussian_filter1d(speed, 0.5 * mean_step, mode="nearest")
    start, stop = t0 - 0.3 * step_frames[0], landings[-1] + 0.25 * step_frames[-1]
    ramp_up = smoothstep((t - start) / (ramp_steps[0] * mean_step))
    ramp_down = smoothstep((stop - t) / (ramp_steps[1] * mean_step))
    speed = speed * np.minimum(ramp_up, ramp_down)
    if num_steps >= 3:  # after the penultimate landing the pelvis moves on by ~a third of a step, then stops
        t_a = landings[-2]
        distance = np.cumsum(speed) / FPS
        last_step = np.interp(landings[-2], t, distance) - np.interp(landings[-3], t, distance)
        wanted = tail_share * last_step
        blend = smoothstep((t - t_a) / (0.5 * mean_step)) * (t > t_a)
        have = speed[t > t_a].sum() / FPS
        weighted = (speed * blend).sum() / FPS
        factor = np.clip(1.0 + (wanted - have) / max(weighted, 1e-9), 0.05, 3.0)
        speed = speed * (1.0 + (factor - 1.0) * blend)
    distance = np.cumsum(speed) / FPS
    distance -= distance[0]
    total = distance[-1]
    window = turn_steps * float(np.max(speeds)) * np.mean(step_frames) / FPS
    heading = _arc_heading(distance, total, path, turn_rad, sign, window)
    step = speed / FPS
    root_xz = np.zeros((num_frames, 2))
    root_xz[1:, 0] = np.cumsum((step * np.sin(heading))[1:])
    root_xz[1:, 1] = np.cumsum((step * np.cos(heading))[1:])

    def place(time, side, width):
        i = int(np.clip(np.round(time), 0, num_frames - 1))
        psi = heading[i]
        left = _SIGN[side] * width
        x = root_xz[i, 0] + left * np.cos(psi) - ankle_back * np.sin(psi)
        z = root_xz[i, 1] - left * np.sin(psi) - ankle_back * np.cos(psi)
        return x, z, psi + _SIGN[side] * toe_out

    other = "right" if lead == "left" else "left"
    stances = {lead: [], other: []}
    stand_width = half_width + 0.01
    for side in (lead, other):
        x, z, yaw = place(0, side, stand_width)
        stances[side].append(_Stance(0, 0, x, z, yaw))
    stances[lead][0].off = int(round(t0))
    stances[lead][0].push_frames, stances[lead][0].push_pitch = 2, 0.25 * push[0][1]
    second_off = landings[0] + (2 * duty[0] - 1) * step_frames[1] if num_steps > 1 else landings[0] + 4
    stances[other][0].off = int(round(second_off))
    stances[other][0].push_frames, stances[other][0].push_pitch = push[0]
    for k in range(num_steps):
        side = lead if k % 2 == 0 else other
        land_k = int(round(landings[k]))
        off_k = num_frames - 1 if offs[k] is None else land_k + int(round(offs[k] - landings[k]))
        closing = offs[k] is None
        stance_len = 2 * duty[min(k + 1, num_steps - 1)] * step_frames[min(k + 1, num_steps - 1)]
        if closing:
            x, z, yaw = place(num_frames - 1, side, stand_width)
        else:
            x, z, yaw = place(land_k + mid_frac * stance_len, side, half_width)
        amp = knee_load[k]
        peak_time = land_k + 0.22 * stance_len
        width = max(0.12 * stance_len, 1.0)

        def knee_fn(frames, amp=amp, peak_time=peak_time, width=width, closing=closing, land_k=land_k,
                    stance_len=stance_len):
            base = knee_base[0] if isinstance(knee_base, tuple) else knee_base
            value = base + amp * np.exp(-0.5 * ((frames - peak_time) / width) ** 2)
            if isinstance(knee_base, tuple):  # running: bend through the stance
                s = np.clip((frames - land_k) / stance_len, 0, 1)
                value = knee_base[0] + (knee_base[1] - knee_base[0]) * np.sin(np.pi * np.minimum(s, 0.5))
                if closing:
                    value = np.where(frames > land_k + stance_len * 0.5,
                                     _STAND_KNEE + (knee_base[1] - _STAND_KNEE) * np.exp(-0.5 * ((frames - land_k - 0.5 * stance_len) / 4) ** 2),
                                     value)
            return value

        lf, lp = land[k]
        pf, pp = push[min(k + 1, num_steps - 1)] if not closing else (0, 0.0)
        stance = _Stance(land_k, off_k, x, z, yaw, land_frames=lf, land_pitch=lp, push_frames=pf,
                         push_pitch=pp, knee=knee_fn)
        stances[side].append(stance)
    for side in SIDES:  # keep rockers inside their stance
        for st in stances[side]:
            length = st.off - st.land
            st.push_frames = int(min(st.push_frames, max(length - st.land_frames - 1, 0)))
    phase = np.interp(t, landings, np.arange(num_steps, dtype=np.float64))
    lead_phase = phase if lead == "left" else phase - 1.0
    envelope_ = speed / max(float(np.max(speed)), 1e-6)
    return dict(num_frames=num_frames, root_xz=root_xz, heading=heading, stances=stances,
                left_phase=lead_phase, envelope=envelope_, landings=landings, speed=speed)


def _pelvis_gait(g, yaw_amp, roll_amp, sway_amp, tilt):
    """Pelvis rotation (the swinging side forward), obliquity (swing side drops), lateral sway toward
    the stance foot and forward tilt, from the gait phase (left landing at even phases)."""
    phi = np.pi * g["left_phase"]
    env = g["envelope"]
    angles = np.zeros((g["num_frames"], 3))
    angles[:, 1] = yaw_amp * env * np.cos(phi)      # left heel strike: left hip forward = turned right
    angles[:, 1] *= -1
    angles[:, 2] = roll_amp * env * np.cos(phi - 0.55 * np.pi)  # Rz sign: + drops the right hip
    angles[:, 0] = tilt * env
    sway = sway_amp * env * np.cos(phi - 0.55 * np.pi)  # + toward the left foot at its mid-stance
    root = g["root_xz"].copy()
    root[:, 0] += sway * np.cos(g["heading"])
    root[:, 1] -= sway * np.sin(g["heading"])
    return angles, root


# --- the families ---------------------------------------------------------------------------------

# step length / leg length (hip joint to floor) and cadence (steps/min) per speed
_WALK_SPEEDS = {"slow": ((0.55, 0.65), (85, 98)), "normal": ((0.72, 0.8), (100, 114)),
                "fast": ((0.85, 0.93), (115, 128))}


def walk(rng: np.random.Generator, body: Body) -> ActionSample:
    """Walking from standing to standing.

    params: direction {"forward","backward"}, speed {"slow","normal","fast"},
    path {"straight","circle","turn"}, turn_side {"left","right",None}, turn_deg (path "turn": 45, 90,
    135 or 180, the total heading change; "circle": 270..360 degrees walked around the circle;
    straight: 0), steps (foot steps, the last one closing beside the other foot); _speed_mps.
    """
    direction = str(rng.choice(["forward", "forward", "backward"]))
    speed_name = str(rng.choice(list(_WALK_SPEEDS)))
    path = str(rng.choice(["straight", "straight", "circle", "turn"]))
    return _walk(rng, body, direction, speed_name, path)


def _walk(rng, body, direction, speed_name, path, turn_side=None, turn_deg=None, steps=None):
    scale = _scale(body)
    (r_lo, r_hi), (c_lo, c_hi) = _WALK_SPEEDS[speed_name]
    cadence = rng.uniform(c_lo, c_hi)
    step_length = rng.uniform(r_lo, r_hi) * (body.leg_length + 0.065 * scale)
    if direction == "backward":  # backward steps are shorter and a little slower
        step_length *= rng.uniform(0.6, 0.7)
        cadence *= 0.92
    speed = step_length * cadence / 60.0
    step_frames = 60.0 / cadence * FPS
    if path == "straight":
        turn_side, turn_deg = None, 0
    else:
        turn_side = turn_side or str(rng.choice(["left", "right"]))
        if turn_deg is None:
            turn_deg = int(rng.choice([45, 90, 135, 180])) if path == "turn" else int(rng.integers(27, 37) * 10)
    turn_steps = {0: 0, 45: 2, 90: 3, 135: 4, 180: 5}.get(turn_deg, 0) if path == "turn" else 0
    start_rest, end_rest = int(rng.integers(6, 13)), int(rng.integers(6, 12))
    budget = (MAX_FRAMES - start_rest - end_rest - 6) / step_frames
    lo = {"straight": 3, "turn": turn_steps + 4, "circle": 9}[path]
    hi = int(min(budget, {"straight": 14, "turn": 16, "circle": 18}[path]))
    lo = min(lo, hi)
    num_steps = steps if steps is not None else int(rng.integers(lo, hi + 1))
    if path == "circle":  # a circle needs room: at least ~0.45 m radius for the path walked
        num_steps = max(num_steps, lo)
    frames = np.full(num_steps, step_frames)
    frames[0] = 0.8 * step_frames
    amp = {"slow": 0.8, "normal": 1.0, "fast": 1.2}[speed_name]
    duty = np.full(num_steps, {"slow": 0.62, "normal": 0.6, "fast": 0.58}[speed_name])
    speeds = np.full(num_steps, speed)
    lead = str(rng.choice(["left", "right"]))
    land = [(2, {"slow": -0.22, "normal": -0.3, "fast": -0.36}[speed_name])] * num_steps
    push_frames = int(round(0.45 * step_frames))
    push = [(push_frames, {"slow": 0.75, "normal": 0.9, "fast": 1.0}[speed_name])] * num_steps
    knee_load = np.full(num_steps, 0.22 * amp)
    knee_load[-1] = 0.08
    sign = {"left": 1.0, "right": -1.0, None: 0.0}[turn_side]
    if direction == "backward":
        sign = -sign  # the reversed clip turns the other way
    g = _gait_plan(rng, body, step_frames=frames, duty=duty, speeds=speeds, lead=lead,
                   half_width=0.075 * scale, path=path, sign=sign, turn_rad=np.deg2rad(turn_deg),
                   turn_steps=turn_steps, start_rest=start_rest, end_rest=end_rest, land=land, push=push,
                   knee_load=knee_load, mid_frac=0.46, ankle_back=0.035 * scale)
    pelvis, root_xz = _pelvis_gait(g, yaw_amp=0.07 * amp, roll_amp=0.05 * amp, sway_amp=0.022 * scale,
                                   tilt=0.03 * amp)
    swing = {side: _Swing(height=0.035 * amp * scale, peak=0.3, clearance=0.02 * scale) for side in SIDES}
    plan = _Plan(root_xz=root_xz, heading=g["heading"], stances=g["stances"], pelvis_angles=pelvis,
                 swing=swing, smooth=2.0)
    track, info = _build(plan, body)
    _trunk(track, lean=0.04 * amp * g["envelope"])
    _arm_swing(track, gain=0.8, elbow=0.2 + 0.15 * amp * g["envelope"], elbow_gain=0.35)
    root = info["root"]
    if direction == "backward":
        track, root = _reverse(track, body, root)
    params = dict(direction=direction, speed=speed_name, path=path, turn_side=turn_side, turn_deg=int(turn_deg),
                  steps=int(num_steps), _speed_mps=round(float(speed), 3))
    return ActionSample("walk", params, track)



def _standing_height(body: Body, half_width: float, ankle_back: float = 0.03) -> float:
    """Pelvis height of a relaxed stance (knees at the standing angle)."""
    leg = _Leg(body, "left")
    horizontal = np.hypot(leg.hip[0] - half_width, leg.hip[2] + ankle_back)
    return float(leg.ankle_height + np.sqrt(leg.reach(_STAND_KNEE) ** 2 - horizontal ** 2) - leg.hip[1])


_RUN_SPEEDS = {"jog": ((2.3, 2.9), (150, 165), 0.40), "run": ((3.2, 3.9), (165, 180), 0.34),
               "sprint": ((4.3, 5.0), (180, 195), 0.31)}


def run(rng: np.random.Generator, body: Body) -> ActionSample:
    """Running from standing to standing: ~2-3 accelerating steps, steady running with flight phases
    (no foot on the floor), ~2-3 steps to stop.

    params: speed {"jog","run","sprint"}, path {"straight","turn"}, turn_side {"left","right",None},
    turn_deg (45, 90, 135 or 180 for "turn", 0 straight); _speed_mps, _steps.
    """
    scale = _scale(body)
    speed_name = str(rng.choice(list(_RUN_SPEEDS)))
    path = str(rng.choice(["straight", "straight", "turn"]))
    (v_lo, v_hi), (c_lo, c_hi), duty_run = _RUN_SPEEDS[speed_name]
    speed = rng.uniform(v_lo, v_hi) * np.sqrt(scale)
    cadence = rng.uniform(c_lo, c_hi)
    turn_side = str(rng.choice(["left", "right"])) if path == "turn" else None
    turn_deg = int(rng.choice([45, 90, 135, 180])) if path == "turn" else 0
    step_run = 60.0 / cadence * FPS
    ramp = [0.3, 0.55, 0.8] if speed_name != "jog" else [0.4, 0.75]
    cruise = int(rng.integers(4, 9)) + (2 if path == "turn" else 0)
    fractions = np.array(ramp + [1.0] * cruise + [0.75, 0.45, 0.2][-len(ramp):])
    num_steps = len(fractions)
    frames = np.array([60.0 / (70 + (cadence - 70) * min(f * 1.3, 1.0)) * FPS for f in fractions])
    frames[0] *= 0.8
    start_rest, end_rest = int(rng.integers(6, 11)), int(rng.integers(16, 20))
    while start_rest + end_rest + frames.sum() + 6 > MAX_FRAMES and cruise > 1:
        fractions = np.delete(fractions, len(ramp))
        frames = np.delete(frames, len(ramp))
        cruise -= 1
    num_steps = len(fractions)
    duty = np.array([0.62 - (0.62 - duty_run) * min(f * 1.2, 1.0) for f in fractions])
    speeds = speed * fractions
    lead = str(rng.choice(["left", "right"]))
    land = [(0, 0.0) if f > 0.5 else (1, -0.15) for f in fractions]
    push = [(max(2, int(round(0.45 * 2 * d * fr))), 0.85 + 0.25 * min(f, 1.0)) for d, fr, f in zip(duty, frames, fractions)]
    knee_load = np.zeros(num_steps)
    g = _gait_plan(rng, body, step_frames=frames, duty=duty, speeds=speeds, lead=lead, half_width=0.055 * scale,
                   path=path, sign={"left": 1.0, "right": -1.0, None: 0.0}[turn_side],
                   turn_rad=np.deg2rad(turn_deg), turn_steps={0: 0, 45: 2, 90: 3, 135: 4, 180: 5}[turn_deg],
                   start_rest=start_rest, end_rest=end_rest, land=land, push=push, knee_load=knee_load,
                   knee_base=(0.3, 0.72), mid_frac=0.42, ankle_back=0.02 * scale, toe_out=0.05,
                   ramp_steps=(0.8, 0.8))
    pelvis, root_xz = _pelvis_gait(g, yaw_amp=0.09, roll_amp=0.04, sway_amp=0.01 * scale, tilt=0.06)
    swing_height = {"jog": 0.14, "run": 0.22, "sprint": 0.3}[speed_name] * scale
    swing = {side: _Swing(height=swing_height, peak=0.4, clearance=0.03 * scale) for side in SIDES}
    plan = _Plan(root_xz=root_xz, heading=g["heading"], stances=g["stances"], pelvis_angles=pelvis, swing=swing,
                 gap_fill="ballistic", smooth=1.0)
    track, _ = _build(plan, body)
    env = g["envelope"]
    lean = {"jog": 0.08, "run": 0.12, "sprint": 0.18}[speed_name]
    _trunk(track, lean=lean * env)
    _arm_swing(track, gain=1.4, elbow=0.25 + 1.15 * env, elbow_gain=0.2, abduct=0.1)
    params = dict(speed=speed_name, path=path, turn_side=turn_side, turn_deg=turn_deg,
                  _speed_mps=round(float(speed), 3), _steps=int(num_steps))
    return ActionSample("run", params, track)


def _lateral_stances(body, side, num_steps, stride, step_frames, swing_frames, pause, start_rest, half_width,
                     knee=0.12):
    """Side steps: the leading foot (on `side`) steps out by `stride`, the other closes; `pause`
    frames of standing after each closing step (0: continuous sideways walking)."""
    sign = _SIGN[side]
    lead, trail = side, ("right" if side == "left" else "left")
    ankle_back = 0.03 * _scale(body)
    knee_fn = lambda frames: np.full(np.shape(frames), knee)  # noqa: E731
    stances = {lead: [_Stance(0, 0, sign * half_width, -ankle_back, sign * 0.08)],
               trail: [_Stance(0, 0, -sign * half_width, -ankle_back, -sign * 0.08)]}
    t = float(start_rest)
    for k in range(num_steps):
        foot = lead if k % 2 == 0 else trail
        previous = stances[foot][-1]
        previous.off = int(round(t))
        previous.push_frames, previous.push_pitch = 2, 0.3
        land_t = int(round(t + swing_frames))
        x = previous.x + sign * stride
        stances[foot].append(_Stance(land_t, 0, x, -ankle_back, previous.yaw, land_frames=1, land_pitch=0.12,
                                     knee=knee_fn))
        t = t + step_frames + (pause if k % 2 == 1 else 0)
    end = int(round(t - step_frames + swing_frames)) + 1
    return stances, end


def _lateral(rng, body, side, num_steps, stride, step_frames, swing_frames, pause, end_rest):
    scale = _scale(body)
    half_width = 0.085 * scale
    sigma = 0.4 * step_frames if pause == 0 else 0.3 * step_frames
    start_rest = max(int(rng.integers(6, 12)), int(np.ceil(2.5 * sigma)))
    end_rest = max(end_rest, int(np.ceil(2.5 * sigma)))
    stances, end = _lateral_stances(body, side, num_steps, stride, step_frames, swing_frames, pause, start_rest,
                                    half_width)
    num_frames = end + end_rest
    for foot in SIDES:
        stances[foot][-1].off = num_frames - 1
    t = np.arange(num_frames)
    latest = np.zeros((num_frames, 2))
    for index, foot in enumerate(SIDES):
        for st in stances[foot]:
            latest[t >= st.land, index] = st.x
    middle = latest.mean(axis=1)
    root_x = gaussian_filter1d(middle, sigma, mode="nearest")
    root_xz = np.stack([root_x, np.zeros(num_frames)], -1)
    pelvis = np.zeros((num_frames, 3))
    swing = {foot: _Swing(height=0.05 * scale, peak=0.45, clearance=0.02 * scale) for foot in SIDES}
    plan = _Plan(root_xz=root_xz, heading=np.zeros(num_frames), stances=stances, pelvis_angles=pelvis,
                 swing=swing, smooth=1.5)
    track, info = _build(plan, body)
    _trunk(track, lean=0.02)
    for arm in SIDES:
        track.shoulder_abduct(arm, 0.1 + 0.08 * np.abs(track.angles[:, L_HIP if arm == "left" else R_HIP, 2]) / 0.3)
        track.elbow_flex(arm, 0.25)
    return track


_SIDEWAYS = {"slow": (0.36, 90), "normal": (0.48, 105), "fast": (0.6, 120)}


def walk_sideways(rng: np.random.Generator, body: Body) -> ActionSample:
    """Walking sideways: the leading foot steps out to `side`, the other closes, repeatedly; heading
    fixed, hips abduct alternately.

    params: side {"left","right"}, speed {"slow","normal","fast"}, steps (foot steps, even); _speed_mps.
    """
    side = str(rng.choice(SIDES))
    speed_name = str(rng.choice(list(_SIDEWAYS)))
    stride, cadence = _SIDEWAYS[speed_name]
    stride *= _scale(body) * rng.uniform(0.9, 1.1)
    step_frames = 60.0 / (cadence * rng.uniform(0.93, 1.07)) * FPS
    pairs_max = int((MAX_FRAMES - 30) / (2 * step_frames))
    num_steps = 2 * int(rng.integers(2, min(pairs_max, 7) + 1))
    track = _lateral(rng, body, side, num_steps, stride, step_frames, 0.45 * step_frames, 0, int(rng.integers(8, 12)))
    params = dict(side=side, speed=speed_name, steps=num_steps,
                  _speed_mps=round(float(stride / (2 * step_frames / FPS)), 3))
    return ActionSample("walk_sideways", params, track)


def side_step(rng: np.random.Generator, body: Body) -> ActionSample:
    """Discrete side steps: the foot on `side` steps out, the other closes beside it, a short pause,
    `steps` times; then standing.

    params: side {"left","right"}, steps 1..4; _step_m.
    """
    side = str(rng.choice(SIDES))
    steps = int(rng.integers(1, 5))
    stride = rng.uniform(0.28, 0.42) * _scale(body)
    step_frames = rng.uniform(9, 12)
    track = _lateral(rng, body, side, 2 * steps, stride, step_frames, 0.6 * step_frames, int(rng.integers(3, 9)),
                     int(rng.integers(10, 16)))
    track = track.held_to(MIN_FRAMES)
    return ActionSample("side_step", dict(side=side, steps=steps, _step_m=round(float(stride), 3)), track)


def turn(rng: np.random.Generator, body: Body) -> ActionSample:
    """Turning in place by stepping: the foot on the turning side opens, the other follows, each
    step turning ~30-40 deg, while the heading changes smoothly by angle_deg.

    params: side {"left","right"}, angle_deg one of 45, 90, 135, 180, 270, 360.
    """
    side = str(rng.choice(SIDES))
    angle = int(rng.choice([45, 90, 135, 180, 270, 360]))
    scale = _scale(body)
    sign = _SIGN[side]
    per_step = rng.uniform(30, 40)
    num_steps = max(2, int(np.ceil(angle / per_step)) + 1)
    step_frames = rng.uniform(8.5, 11.0)
    swing_frames = 0.6 * step_frames
    start_rest, end_rest = int(rng.integers(6, 12)), int(rng.integers(8, 12))
    while start_rest + end_rest + num_steps * step_frames + 4 > MAX_FRAMES:
        step_frames *= 0.95
        swing_frames = 0.6 * step_frames
    landings = start_rest + swing_frames + step_frames * np.arange(num_steps)
    num_frames = int(np.ceil(landings[-1])) + end_rest
    t = np.arange(num_frames, dtype=np.float64)
    turn_start, turn_end = start_rest - 1.0, landings[-1] - 0.3 * step_frames
    progress = (t - turn_start) / (turn_end - turn_start)
    heading = sign * np.deg2rad(angle) * _ease(progress)
    half_width = 0.085 * scale
    ankle_back = 0.03 * scale
    lead, trail = side, ("right" if side == "left" else "left")

    def place(psi, foot):
        left = _SIGN[foot] * half_width
        return left * np.cos(psi) - ankle_back * np.sin(psi), -left * np.sin(psi) - ankle_back * np.cos(psi)

    stances = {}
    for foot in SIDES:
        x, z = place(0.0, foot)
        stances[foot] = [_Stance(0, 0, x, z, _SIGN[foot] * 0.06)]
    for k in range(num_steps):
        foot = lead if k % 2 == 0 else trail
        land_k = int(round(landings[k]))
        previous = stances[foot][-1]
        previous.off = int(round(landings[k] - swing_frames))
        previous.push_frames, previous.push_pitch = 2, 0.25
        target = heading[min(int(round(landings[k] + step_frames)), num_frames - 1)] if k < num_steps - 2 else heading[-1]
        x, z = place(target, foot)
        stances[foot].append(_Stance(land_k, 0, x, z, target + _SIGN[foot] * 0.06, land_frames=1, land_pitch=0.1,
                                     knee=lambda f: np.full(np.shape(f), 0.12)))
    for foot in SIDES:
        stances[foot][-1].off = num_frames - 1
    # the pelvis leans toward the supporting foot
    support = np.zeros(num_frames)
    for index, foot in enumerate(SIDES):
        for st in stances[foot]:
            support[st.land: st.off + 1] += 1.0 if foot == "left" else -1.0
    sway = gaussian_filter1d(support, 0.3 * step_frames, mode="nearest") * 0.015 * scale
    root_xz = np.stack([sway * np.cos(heading), -sway * np.sin(heading)], -1)
    pelvis = np.zeros((num_frames, 3))
    swing = {foot: _Swing(height=0.04 * scale, peak=0.45, clearance=0.02 * scale) for foot in SIDES}
    plan = _Plan(root_xz=root_xz, heading=heading, stances=stances, pelvis_angles=pelvis, swing=swing, smooth=1.5)
    track, _ = _build(plan, body)
    _trunk(track, lean=0.02)
    track.neck_twist(0.15 * sign * np.sin(np.pi * np.clip(progress, 0, 1)))  # look into the turn
    for arm in SIDES:
        track.shoulder_abduct(arm, 0.08)
        track.elbow_flex(arm, 0.3)
    track = track.held_to(MIN_FRAMES)
    return ActionSample("turn", dict(side=side, angle_deg=angle, _steps=num_steps), track)


def _ease(progress):
    """0 -> 1, smooth start and stop with a steady middle (a smoothstep of a stretched ramp)."""
    p = np.clip(np.asarray(progress, np.float64), 0.0, 1.0)
    ramp = 0.25
    # velocity: smooth rise over `ramp`, flat, smooth fall; integrated and normalised
    t = np.linspace(0, 1, 401)
    v = smoothstep(t / ramp) * smoothstep((1 - t) / ramp)
    area = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
    return np.interp(p, t, area / area[-1])


def hop(rng: np.random.Generator, body: Body) -> ActionSample:
    """Hopping on one foot: the weight shifts over `foot`, the other foot is lifted behind (knee bent
    ~75 deg) and held, `count` hops (crouch, push-off on the toes, flight, toe landing), then the
    foot comes down.

    params: foot {"left","right"} (the hopping foot), count 2..6, direction {"in_place","forward"}; _hop_m.
    """
    foot = str(rng.choice(SIDES))
    count = int(rng.integers(2, 7))
    direction = str(rng.choice(["in_place", "forward"]))
    scale = _scale(body)
    free = "right" if foot == "left" else "left"
    half_width = 0.085 * scale
    ankle_back = 0.03 * scale
    hop_length = rng.uniform(0.25, 0.4) * scale if direction == "forward" else 0.0
    stance_frames = int(rng.integers(6, 8))
    flight_frames = int(rng.integers(4, 6))
    start_rest = int(rng.integers(6, 10))
    lift_at = start_rest + 8
    first_hop = lift_at + 10
    period = stance_frames + flight_frames
    last_land = first_hop + (count - 1) * period + flight_frames
    down_at = last_land + 10
    num_frames = down_at + 10 + int(rng.integers(6, 10))
    sign = _SIGN[foot]
    hop_knee = lambda f, land=0: 0.3 + 0.35 * np.sin(np.pi * np.clip((f - land) / stance_frames, 0, 1))  # noqa
    stances = {foot: [], free: []}
    z = -ankle_back
    stances[foot].append(_Stance(0, first_hop - flight_frames, sign * half_width, z, sign * 0.06,
                                 push_frames=3, push_pitch=0.7,
                                 knee=lambda f: np.where(f < lift_at, _STAND_KNEE, 0.12 + 0.35 * np.clip((f - (first_hop - flight_frames - 6)) / 6, 0, 1))))
    for i in range(count):
        land = first_hop + i * period
        z += hop_length
        off = land + stance_frames if i < count - 1 else num_frames - 1
        knee = (lambda f, land=land: hop_knee(f, land)) if i < count - 1 else \
            (lambda f, land=land: np.where(f < land + stance_frames, hop_knee(f, land),
                                           0.12 + 0.35 * np.exp(-0.5 * ((f - land - stance_frames) / 3) ** 2)))
        stances[foot].append(_Stance(land, off, sign * half_width, z, sign * 0.06, land_frames=2, land_pitch=0.35,
                                     push_frames=3 if i < count - 1 else 0, push_pitch=0.7, knee=knee))
    stances[free].append(_Stance(0, lift_at, -sign * half_width, -ankle_back, -sign * 0.06, push_frames=2,
                                 push_pitch=0.4))
    stances[free].append(_Stance(down_at, num_frames - 1, -sign * half_width, z, -sign * 0.06, land_frames=1,
                                 land_pitch=0.15, knee=lambda f: np.full(np.shape(f), 0.1)))
    t = np.arange(num_frames, dtype=np.float64)
    # pelvis over the hopping foot, forward with the hops
    shift = smoothstep((t - start_rest) / 8) * smoothstep((num_frames - 8 - t) / 8)
    root_x = sign * (half_width - 0.015 * scale) * shift
    centres = [(0.0, -ankle_back), (first_hop - flight_frames - 3.0, -ankle_back)]
    for i in range(count):
        centres.append((first_hop + i * period + 0.5 * stance_frames, -ankle_back + (i + 1) * hop_length))
    centres.append((num_frames - 1.0, z))
    times, values = zip(*centres)
    root_z = gaussian_filter1d(np.interp(t, times, values), 2.0, mode="nearest") + ankle_back
    root_xz = np.stack([root_x, root_z], -1)
    pelvis = np.zeros((num_frames, 3))
    pelvis[:, 2] = sign * 0.03 * shift  # pelvic obliquity: the free side hip drops a little
    # the free foot held behind: hip flexed ~15 deg, knee ~75 deg
    leg = _Leg(body, free)
    hold = leg.hip + _apply(_rx(-0.25), leg.thigh + _apply(_rx(1.3), leg.shin))
    hold_rel = np.broadcast_to(hold, (num_frames, 3)).copy()
    weight = smoothstep((t - lift_at) / 7) * smoothstep((down_at - t) / 7)
    swing = {foot: _Swing(height=0.04 * scale, peak=0.5, clearance=0.015),
             free: _Swing(height=0.05, peak=0.5, clearance=0.03, hold_rel=hold_rel, hold_weight=weight,
                          hold_pitch=np.full(num_frames, 0.9))}
    plan = _Plan(root_xz=root_xz, heading=np.zeros(num_frames), stances=stances, pelvis_angles=pelvis, swing=swing,
                 gap_fill="ballistic", smooth=1.0)
    track, _ = _build(plan, body)
    _trunk(track, lean=0.08 * shift)
    for arm in SIDES:  # arms out a little for balance, pumping with the hops
        track.shoulder_abduct(arm, 0.1 + 0.25 * shift)
        track.elbow_flex(arm, 0.3 + 0.5 * shift)
        track.shoulder_flex(arm, 0.15 * shift)
    return ActionSample("hop", dict(foot=foot, count=count, direction=direction, _hop_m=round(float(hop_length), 3)),
                        track)


def jump(rng: np.random.Generator, body: Body) -> ActionSample:
    """Two-footed jumps: crouch (knees and hips flex, arms swing back), push-off (heels rise, arms
    swing forward and up), flight on a ballistic parabola, toe-first landing into a crouch, then the
    next jump or recovery to standing.

    params: kind {"in_place","forward"}, count 1..3, height {"low","high"}, distance_m (total
    forward distance of the feet; 0.0 in place); _rise_m (pelvis rise at the apex above take-off).
    """
    kind = str(rng.choice(["in_place", "forward"]))
    count = int(rng.integers(1, 4))
    height_name = str(rng.choice(["low", "high"]))
    scale = _scale(body)
    half_width = 0.09 * scale
    ankle_back = 0.03 * scale
    stand = _standing_height(body, half_width, ankle_back)
    depth = (rng.uniform(0.12, 0.17) if height_name == "low" else rng.uniform(0.2, 0.27)) * scale
    rise = rng.uniform(0.08, 0.13) if height_name == "low" else rng.uniform(0.25, 0.35)
    flight = max(3, int(round(np.sqrt(8 * rise / GRAVITY) * FPS)))
    rise = GRAVITY * (flight / FPS) ** 2 / 8
    v0 = GRAVITY * flight / FPS / 2 / FPS  # m per frame at take-off
    per_jump = (rng.uniform(0.4, 0.8) if height_name == "low" else rng.uniform(0.6, 1.1)) * scale if kind == "forward" else 0.0
    take_off = stand + 0.05 * scale
    crouch_frames = int(rng.integers(9, 13))
    push_frames = int(np.clip(np.floor(3 * (take_off - stand + depth) / v0), 4, 6))
    absorb_depth = 0.65 * depth
    absorb_frames = int(np.clip(np.floor(3 * (take_off - stand + absorb_depth) / v0), 3, 6))
    start_rest = int(rng.integers(6, 11))
    t_c0 = start_rest
    t_c1 = t_c0 + crouch_frames
    knots = [(0, stand, 0.0), (t_c0, stand, 0.0), (t_c1, stand - depth, 0.0)]
    z_knots = [(0, 0.0, 0.0), (t_c0, 0.0, 0.0), (t_c1, -0.03, 0.0)]
    arm_knots = [(0, 0.0, 0.0), (t_c0, 0.0, 0.0), (t_c1, -0.9, 0.0)]
    lean_knots = [(0, 0.0, 0.0), (t_c0, 0.0, 0.0), (t_c1, 0.55 if height_name == "high" else 0.4, 0.0)]
    feet_z = [0.0]
    events = []
    t = t_c1
    for j in range(count):
        t_to = t + push_frames
        t_ld = t_to + flight
        t_ab = t_ld + absorb_frames
        z_from = feet_z[-1]
        z_to_feet = z_from + per_jump
        z_takeoff = z_from + (0.12 * scale if kind == "forward" else 0.0)
        z_land = z_to_feet - (0.1 * scale if kind == "forward" else 0.0)
        vh = (z_land - z_takeoff) / flight
        knots += [(t_to, take_off, v0), (t_ld, take_off, -v0), (t_ab, stand - absorb_depth, 0.0)]
        z_knots += [(t_to, z_takeoff, vh), (t_ld, z_land, vh), (t_ab, z_to_feet - 0.03, 0.0)]
        arm_up = 2.3 if height_name == "high" else 1.4
        arm_knots += [(t_to, arm_up, 0.0), (t_ld, 0.9, -0.1), (t_ab, -0.3 if j < count - 1 else 0.4, 0.0)]
        lean_knots += [(t_to, 0.05, 0.0), (t_ld, 0.15, 0.0), (t_ab, 0.45 if height_name == "high" else 0.35, 0.0)]
        events.append((t_to, t_ld))
        feet_z.append(z_to_feet)
        t = t_ab
    t_rec = t + int(rng.integers(9, 13))
    knots.append((t_rec, stand, 0.0))
    z_knots.append((t_rec, feet_z[-1], 0.0))
    arm_knots.append((t_rec, 0.0, 0.0))
    lean_knots.append((t_rec, 0.0, 0.0))
    num_frames = t_rec + int(rng.integers(6, 11))
    height = _spline(num_frames, knots)
    root_z = _spline(num_frames, z_knots)
    stances = {}
    for foot in SIDES:
        sign = _SIGN[foot]
        st = [_Stance(0, events[0][0], sign * half_width, -ankle_back, sign * 0.07, push_frames=3, push_pitch=0.9)]
        for j, (t_to, t_ld) in enumerate(events):
            off = events[j + 1][0] if j + 1 < count else num_frames - 1
            st.append(_Stance(t_ld, off, sign * half_width, feet_z[j + 1] - ankle_back, sign * 0.07, land_frames=2,
                              land_pitch=0.5, push_frames=3 if j + 1 < count else 0, push_pitch=0.9))
        stances[foot] = st
    pelvis = np.zeros((num_frames, 3))
    lean = _spline(num_frames, lean_knots)
    pelvis[:, 0] = 0.5 * lean
    swing = {foot: _Swing(height=0.6 * rise + (0.12 if height_name == "high" else 0.03) * scale, peak=0.5,
                          clearance=0.03) for foot in SIDES}
    plan = _Plan(root_xz=np.stack([np.zeros(num_frames), root_z], -1), heading=np.zeros(num_frames),
                 stances=stances, pelvis_angles=pelvis, swing=swing, height=height, smooth=0.0)
    track, _ = _build(plan, body)
    track.spine_flex(0.5 * lean)
    track.neck_flex(-0.6 * lean)
    arms = _spline(num_frames, arm_knots)
    for arm in SIDES:
        track.shoulder_flex(arm, arms)
        track.shoulder_abduct(arm, 0.1)
        track.elbow_flex(arm, 0.25 + 0.2 * np.abs(arms) / 2.3)
    params = dict(kind=kind, count=count, height=height_name, distance_m=round(float(feet_z[-1]), 2),
                  _rise_m=round(float(rise), 3))
    return ActionSample("jump", params, track)


FAMILIES = {"walk": walk, "walk_sideways": walk_sideways, "run": run, "jump": jump, "turn": turn,
            "side_step": side_step, "hop": hop}
