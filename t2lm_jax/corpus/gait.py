"""The gait planner of the locomotion families (walk, walk_sideways, run, jump, turn, side_step, hop).

How a clip is made. A family plans the motion in the world: the pelvis path (x, z) and heading,
pelvis angles (rotation, obliquity, tilt), and for each foot a list of stances (`Stance`: where the
foot stands flat, when it lands and leaves, its heel/toe rocker at landing and push-off, a knee
target for the stance leg), collected in a `Plan`. `build` then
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
the opposite hip (`arm_swing`), the trunk counter-rotates the pelvis (`trunk`).

`gait_plan` lays out an alternating gait from standing to standing (per-step durations, stance
shares and speeds; straight, circular or turning paths) and `pelvis_gait` the pelvis motion that
goes with it; `lateral` builds side steps (walking sideways, discrete side steps); `reverse` plays
a track backwards (backward walking is forward walking played in reverse, kinematically close to
true backward gait).

Gait numbers used (adult, 20 fps): walking cadence 88-130 steps/min, speed 0.65-1.8 m/s, stance
~60 % of the cycle (double support ~10 % each side), heel strike with the foot ~15 deg toe-up, heel
rise in terminal stance, swing knee ~60 deg; running cadence 150-195, stance 28-38 % of the cycle
with flight phases, stance knee ~40 deg, swing knee ~90-120 deg, trunk lean 5-12 deg.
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
    Body,
    PoseTrack,
    euler_matrices,
    body_frame_joints,
    smoothstep,
)

GRAVITY = 9.81
MAX_FRAMES = 196
MIN_FRAMES = 41  # features have T - 1 frames; HumanML3D's reader keeps 40 or more
SWING, FLAT, TOE, HEEL = 0, 1, 2, 3
SIGN = {"left": 1.0, "right": -1.0}
LEG_JOINTS = {"left": (L_HIP, L_KNEE, L_ANKLE), "right": (R_HIP, R_KNEE, R_ANKLE)}
STAND_KNEE = 0.06  # rad: a relaxed standing knee
KNEE_MIN = 0.03  # the straightest knee the solver allows


# --- small geometry helpers -----------------------------------------------------------------------


def rx(a):
    a = np.asarray(a, np.float64)
    c, s, o, z = np.cos(a), np.sin(a), np.ones_like(a), np.zeros_like(a)
    return np.stack([o, z, z, z, c, -s, z, s, c], -1).reshape(a.shape + (3, 3))


def ry(a):
    a = np.asarray(a, np.float64)
    c, s, o, z = np.cos(a), np.sin(a), np.ones_like(a), np.zeros_like(a)
    return np.stack([c, z, s, z, o, z, -s, z, c], -1).reshape(a.shape + (3, 3))


def to_euler(matrix):
    """Inverse of body's Euler convention R = Rz @ Rx @ Ry: [..., 3, 3] -> [..., 3] (x, y, z)."""
    x = np.arcsin(np.clip(matrix[..., 2, 1], -1.0, 1.0))
    y = np.arctan2(-matrix[..., 2, 0], matrix[..., 2, 2])
    z = np.arctan2(-matrix[..., 0, 1], matrix[..., 1, 1])
    return np.stack([x, y, z], -1)


def wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def apply(matrix, vector):
    return np.einsum("...ij,...j->...i", matrix, vector)


def hermite(tau, p0, v0, p1, v1, duration):
    """Cubic Hermite at tau in [0, 1] (broadcast over trailing dims); v0, v1 per unit of duration."""
    tau = np.asarray(tau, np.float64)
    t2, t3 = tau * tau, tau * tau * tau
    h00, h10, h01, h11 = 2 * t3 - 3 * t2 + 1, t3 - 2 * t2 + tau, -2 * t3 + 3 * t2, t3 - t2
    expand = (slice(None),) + (None,) * (np.ndim(p0))
    return (h00[expand] * p0 + h10[expand] * duration * v0 + h01[expand] * p1 + h11[expand] * duration * v1)


def spline(num_frames: int, knots) -> np.ndarray:
    """[T] piecewise cubic Hermite through knots (frame, value, slope per frame); flat outside."""
    knots = sorted(knots, key=lambda k: k[0])
    t = np.arange(num_frames, dtype=np.float64)
    out = np.full(num_frames, float(knots[0][1]))
    for (ta, pa, va), (tb, pb, vb) in zip(knots[:-1], knots[1:]):
        inside = (t >= ta) & (t <= tb)
        if tb > ta and inside.any():
            out[inside] = hermite((t[inside] - ta) / (tb - ta), np.float64(pa), np.float64(va),
                                  np.float64(pb), np.float64(vb), tb - ta)
    out[t > knots[-1][0]] = knots[-1][1]
    return out


def skew_bump(tau, peak: float):
    """0 at tau = 0 and 1, maximum 1 at tau = peak (a normalised tau^p (1 - tau)^q)."""
    tau = np.clip(np.asarray(tau, np.float64), 0.0, 1.0)
    p, q = (2.0 * peak / (1 - peak), 2.0) if peak <= 0.5 else (2.0, 2.0 * (1 - peak) / peak)
    norm = peak ** p * (1 - peak) ** q
    return tau ** p * (1 - tau) ** q / norm


class Leg:
    """Rest geometry of one leg of a body."""

    def __init__(self, body: Body, side: str):
        hip, knee, ankle = LEG_JOINTS[side]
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
        yaw_m, foot_m = ry(yaw), ry(yaw) @ rx(pitch)
        toe_pivot = flat + apply(yaw_m, self.toe) - apply(foot_m, self.toe)
        heel_pivot = flat + apply(yaw_m, self.heel) - apply(foot_m, self.heel)
        mode = np.asarray(mode)[:, None]
        return np.where(mode == TOE, toe_pivot, np.where(mode == HEEL, heel_pivot, flat))

    def points_y(self, ankle, yaw, pitch):
        """Heights of the toe joint and heel point of feet with the given ankle and orientation."""
        foot_m = ry(yaw) @ rx(pitch)
        return ankle[:, 1] + apply(foot_m, self.toe)[:, 1], ankle[:, 1] + apply(foot_m, self.heel)[:, 1]

    def solve(self, pelvis_rot, hip, ankle, foot_rot, twist):
        """Analytic IK: local Euler angles of hip [T, 3], knee [T] and ankle [T, 3].

        The hip is Rz(abduction) Rx(flexion) Ry(twist) with the twist given; unreachable targets are
        approached along the same direction with the knee at its straightest.
        """
        d = apply(np.swapaxes(pelvis_rot, -1, -2), ankle - hip)
        dist = np.linalg.norm(d, axis=-1)
        longest = float(self.reach(KNEE_MIN))
        dist_c = np.clip(dist, 0.2 * longest, longest)
        d = d * (dist_c / np.maximum(dist, 1e-9))[:, None]
        cos_k = (dist_c ** 2 - self.l1 ** 2 - self.l2 ** 2) / (2 * self.l1 * self.l2)
        knee = np.arccos(np.clip(cos_k, -1.0, 1.0)) - self.k0
        leg = self.thigh[None] + apply(rx(knee), self.shin)
        w = apply(ry(twist), leg)
        r = np.hypot(w[:, 1], w[:, 2])
        beta = np.arctan2(w[:, 2], w[:, 1])
        s = np.arcsin(np.clip(d[:, 2] / np.maximum(r, 1e-9), -1.0, 1.0))
        best_f, best_a = None, None
        for f in (wrap(s - beta), wrap(np.pi - s - beta)):
            y_, x_ = w[:, 1] * np.cos(f) - w[:, 2] * np.sin(f), w[:, 0]
            a = wrap(np.arctan2(d[:, 1], d[:, 0]) - np.arctan2(y_, x_))
            if best_f is None:
                best_f, best_a = f, a
            else:
                take = np.abs(a) < np.abs(best_a)
                best_f, best_a = np.where(take, f, best_f), np.where(take, a, best_a)
        hip_angles = np.stack([best_f, twist, best_a], -1)
        shin_rot = pelvis_rot @ euler_matrices(hip_angles) @ rx(knee)
        ankle_angles = to_euler(np.swapaxes(shin_rot, -1, -2) @ foot_rot)
        return hip_angles, knee, ankle_angles


# --- the plan ---------------------------------------------------------------------------------


@dataclasses.dataclass
class Stance:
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
class Swing:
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
class Plan:
    root_xz: np.ndarray            # [T, 2] pelvis x, z (world)
    heading: np.ndarray            # [T]
    stances: dict                  # side -> list of Stance (sorted, the first at frame 0, the last to T-1)
    pelvis_angles: np.ndarray      # [T, 3] local Euler of the pelvis
    swing: dict                    # side -> Swing
    height: Optional[np.ndarray] = None   # explicit pelvis height (else from the stance legs)
    gap_fill: str = "linear"       # "linear" or "ballistic" where no foot is flat
    smooth: float = 1.0            # Gaussian sigma (frames) on the height
    twist_gain: float = 0.6        # share of the foot's yaw (relative to the pelvis) taken by the hip

    @property
    def num_frames(self) -> int:
        return len(self.heading)


def contact_arrays(plan: Plan, side: str):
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
        knee[frames] = st.knee(frames.astype(np.float64)) if st.knee is not None else STAND_KNEE
        if st.land_frames > 0 and st.land_pitch != 0.0:
            rock = frames[frames < st.land + st.land_frames]
            mode[rock] = HEEL if st.land_pitch < 0 else TOE
            pitch[rock] = st.land_pitch * (1 - smoothstep((rock - st.land) / st.land_frames))
        if st.push_frames > 0 and st.push_pitch != 0.0:
            rock = frames[frames > st.off - st.push_frames]
            mode[rock] = TOE if st.push_pitch > 0 else HEEL
            pitch[rock] = st.push_pitch * ((rock - (st.off - st.push_frames)) / st.push_frames) ** 1.3
    return mode, flat_xz, yaw, pitch, knee


def fill_gaps(values, valid, airborne, kind: str):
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


def build(plan: Plan, body: Body) -> tuple[PoseTrack, dict]:
    """Pose track of a plan (legs solved; the upper body is left to the family)."""
    num_frames = plan.num_frames
    legs = {side: Leg(body, side) for side in SIDES}
    pelvis_rot = ry(plan.heading) @ euler_matrices(plan.pelvis_angles)
    hip_rel = {side: apply(pelvis_rot, legs[side].hip) for side in SIDES}
    contact = {side: contact_arrays(plan, side) for side in SIDES}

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
        design = np.where(bearing, np.minimum(design, height_for(side, ankle, np.nan_to_num(knee, nan=STAND_KNEE))), design)
        limit = np.where(bearing, np.minimum(limit, height_for(side, ankle, KNEE_MIN + 0.01)), limit)
    if plan.height is None:
        valid = np.isfinite(design)
        airborne = np.all([contact[side][0] == SWING for side in SIDES], axis=0)
        height = fill_gaps(np.where(valid, design, 0.0), valid, airborne, plan.gap_fill)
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
            longest = leg.reach(KNEE_MIN + 0.03)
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
            ankle = hermite(tau, foot["ankle"][a], v0, foot["ankle"][b], v1, 1.0)
            ankle[:, 1] += shape.height * skew_bump(tau, shape.peak)
            r0 = foot["pitch"][a] - foot["pitch"][a - 1] if a > prev.land else 0.0
            r1 = foot["pitch"][b + 1] - foot["pitch"][b] if b < nxt.off else 0.0
            pitch = hermite(tau, np.float64(foot["pitch"][a]), np.float64(r0), np.float64(foot["pitch"][b]),
                            np.float64(r1), 1.0)
            yaw0 = foot["yaw"][a]
            yaw = yaw0 + wrap(foot["yaw"][b] - yaw0) * smoothstep(tau)
            if shape.hold_rel is not None:
                w = shape.hold_weight[frames][:, None]
                held = root[frames] + apply(ry(plan.heading[frames]), shape.hold_rel[frames])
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
        relative_yaw = wrap(foot["yaw"] - plan.heading - plan.pelvis_angles[:, 1])
        twist = plan.twist_gain * relative_yaw
        hip_a, knee_a, ankle_a = leg.solve(pelvis_rot, root + hip_rel[side], foot["ankle"],
                                           ry(foot["yaw"]) @ rx(foot["pitch"]), twist)
        hip_j, knee_j, ankle_j = LEG_JOINTS[side]
        track.angles[:, hip_j] = hip_a
        track.angles[:, knee_j, 0] = knee_a
        track.angles[:, ankle_j] = ankle_a
        track.planted[:, index] = (foot["mode"] == FLAT).astype(np.float64)
    set_root_motion(track, body, root)
    return track, dict(root=root, feet=feet)


def set_root_motion(track: PoseTrack, body: Body, root: np.ndarray):
    """`lift` and `free_velocity` that make `realize` put the pelvis at `root` [T, 3]."""
    relative = body_frame_joints(track, body)
    points = [p for side in SIDES for p in FOOT_POINTS[side]]
    track.lift = np.maximum(root[:, 1] + relative[:, points, 1].min(axis=1), 0.0)
    step = np.diff(root[:, [0, 2]], axis=0) * FPS
    step = np.concatenate([step[:1], step])
    psi = track.heading
    track.free_velocity = np.stack([step[:, 0] * np.cos(psi) - step[:, 1] * np.sin(psi),
                                    step[:, 0] * np.sin(psi) + step[:, 1] * np.cos(psi)], -1)


def reverse(track: PoseTrack, body: Body, root: np.ndarray) -> tuple[PoseTrack, np.ndarray]:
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
    set_root_motion(out, body, root)
    return out, root


# --- upper body -----------------------------------------------------------------------------------


def hip_flexion(track: PoseTrack, side: str) -> np.ndarray:
    return -track.angles[:, L_HIP if side == "left" else R_HIP, 0]


def arm_swing(track: PoseTrack, gain: float, elbow, elbow_gain: float = 0.4, abduct=0.08,
              delay: int = 1):
    """Arms swing opposite to the legs: each shoulder follows the other hip's flexion relative to its
    own (delayed a frame), the elbow bends more as the arm comes forward."""
    left_hip, right_hip = hip_flexion(track, "left"), hip_flexion(track, "right")
    difference = (right_hip - left_hip) / 2
    if delay:
        difference = np.concatenate([np.repeat(difference[:1], delay), difference[:-delay]])
    for side, sign in (("left", 1.0), ("right", -1.0)):
        flex = gain * sign * difference
        track.shoulder_flex(side, flex)
        track.shoulder_abduct(side, abduct)
        track.elbow_flex(side, elbow + elbow_gain * np.maximum(flex, 0.0))


def trunk(track: PoseTrack, lean=0.0, counter: float = 1.0):
    """Trunk lean (rad, forward), the upper body turning against the pelvis rotation, head level."""
    track.spine_flex(lean)
    track.neck_flex(-0.5 * np.asarray(lean))
    track.spine_twist(-counter * track.angles[:, PELVIS, 1])
    track.spine_side(0.7 * track.angles[:, PELVIS, 2])  # undo most of the pelvic obliquity


# --- gait planning ---------------------------------------------------------------------------


def scale(body: Body) -> float:
    """The body's size relative to the reference leg (0.821 m hip joint to floor)."""
    return body.leg_length / 0.821


def arc_heading(distance, total, path: str, turn_rad: float, sign: float, turn_window: float):
    """Heading as a function of arc length: constant curvature (circle) or a smooth turn centred on
    the path (its window `turn_window` metres long)."""
    if path == "circle":
        return sign * turn_rad * distance / max(total, 1e-6)
    if path == "turn":
        start = 0.5 * (total - turn_window)
        return sign * turn_rad * smoothstep((distance - start) / max(turn_window, 1e-6))
    return np.zeros_like(distance)


def gait_plan(rng, body, *, step_frames, duty, speeds, lead, half_width, path="straight", sign=0.0,
              turn_rad=0.0, turn_steps=0.0, start_rest=10, end_rest=10, land, push, knee_load,
              knee_base=STAND_KNEE, mid_frac=0.5, ankle_back=0.03, toe_out=0.07, ramp_steps=(1.8, 1.6),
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
    heading = arc_heading(distance, total, path, turn_rad, sign, window)
    step = speed / FPS
    root_xz = np.zeros((num_frames, 2))
    root_xz[1:, 0] = np.cumsum((step * np.sin(heading))[1:])
    root_xz[1:, 1] = np.cumsum((step * np.cos(heading))[1:])

    def place(time, side, width):
        i = int(np.clip(np.round(time), 0, num_frames - 1))
        psi = heading[i]
        left = SIGN[side] * width
        x = root_xz[i, 0] + left * np.cos(psi) - ankle_back * np.sin(psi)
        z = root_xz[i, 1] - left * np.sin(psi) - ankle_back * np.cos(psi)
        return x, z, psi + SIGN[side] * toe_out

    other = "right" if lead == "left" else "left"
    stances = {lead: [], other: []}
    stand_width = half_width + 0.01
    for side in (lead, other):
        x, z, yaw = place(0, side, stand_width)
        stances[side].append(Stance(0, 0, x, z, yaw))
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
                                     STAND_KNEE + (knee_base[1] - STAND_KNEE) * np.exp(-0.5 * ((frames - land_k - 0.5 * stance_len) / 4) ** 2),
                                     value)
            return value

        lf, lp = land[k]
        pf, pp = push[min(k + 1, num_steps - 1)] if not closing else (0, 0.0)
        stance = Stance(land_k, off_k, x, z, yaw, land_frames=lf, land_pitch=lp, push_frames=pf,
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


def pelvis_gait(g, yaw_amp, roll_amp, sway_amp, tilt):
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



def standing_height(body: Body, half_width: float, ankle_back: float = 0.03) -> float:
    """Pelvis height of a relaxed stance (knees at the standing angle)."""
    leg = Leg(body, "left")
    horizontal = np.hypot(leg.hip[0] - half_width, leg.hip[2] + ankle_back)
    return float(leg.ankle_height + np.sqrt(leg.reach(STAND_KNEE) ** 2 - horizontal ** 2) - leg.hip[1])


def lateral_stances(body, side, num_steps, stride, step_frames, swing_frames, pause, start_rest, half_width,
                    knee=0.12):
    """Side steps: the leading foot (on `side`) steps out by `stride`, the other closes; `pause`
    frames of standing after each closing step (0: continuous sideways walking)."""
    sign = SIGN[side]
    lead, trail = side, ("right" if side == "left" else "left")
    ankle_back = 0.03 * scale(body)
    knee_fn = lambda frames: np.full(np.shape(frames), knee)  # noqa: E731
    stances = {lead: [Stance(0, 0, sign * half_width, -ankle_back, sign * 0.08)],
               trail: [Stance(0, 0, -sign * half_width, -ankle_back, -sign * 0.08)]}
    t = float(start_rest)
    for k in range(num_steps):
        foot = lead if k % 2 == 0 else trail
        previous = stances[foot][-1]
        previous.off = int(round(t))
        previous.push_frames, previous.push_pitch = 2, 0.3
        land_t = int(round(t + swing_frames))
        x = previous.x + sign * stride
        stances[foot].append(Stance(land_t, 0, x, -ankle_back, previous.yaw, land_frames=1, land_pitch=0.12,
                                    knee=knee_fn))
        t = t + step_frames + (pause if k % 2 == 1 else 0)
    end = int(round(t - step_frames + swing_frames)) + 1
    return stances, end


def lateral(rng, body, side, num_steps, stride, step_frames, swing_frames, pause, end_rest):
    """Pose track of side steps (`lateral_stances`): the pelvis follows the middle of the feet, the
    arms hang a little out from the body."""
    body_scale = scale(body)
    half_width = 0.085 * body_scale
    sigma = 0.4 * step_frames if pause == 0 else 0.3 * step_frames
    start_rest = max(int(rng.integers(6, 12)), int(np.ceil(2.5 * sigma)))
    end_rest = max(end_rest, int(np.ceil(2.5 * sigma)))
    stances, end = lateral_stances(body, side, num_steps, stride, step_frames, swing_frames, pause, start_rest,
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
    swing = {foot: Swing(height=0.05 * body_scale, peak=0.45, clearance=0.02 * body_scale) for foot in SIDES}
    plan = Plan(root_xz=root_xz, heading=np.zeros(num_frames), stances=stances, pelvis_angles=pelvis,
                swing=swing, smooth=1.5)
    track, info = build(plan, body)
    trunk(track, lean=0.02)
    for arm in SIDES:
        track.shoulder_abduct(arm, 0.1 + 0.08 * np.abs(track.angles[:, L_HIP if arm == "left" else R_HIP, 2]) / 0.3)
        track.elbow_flex(arm, 0.25)
    return track



def place_foot(psi: float, foot: str, half_width: float, ankle_back: float) -> tuple[float, float]:
    """(x, z) of a foot standing `half_width` to its side of the pelvis and `ankle_back` behind it, the body
    turned (about the pelvis) to heading `psi`."""
    left = SIGN[foot] * half_width
    return left * np.cos(psi) - ankle_back * np.sin(psi), -left * np.sin(psi) - ankle_back * np.cos(psi)


def turning_stances(heading: np.ndarray, landings: np.ndarray, swing_frames: float, step_frames: float, lead: str,
                    half_width: float, ankle_back: float, push_pitch: float, land_pitch: float,
                    knee=None, step_knee=None) -> dict:
    """The stances of turning on the spot by stepping: both feet at the start (heading 0), then a step of
    each foot in turn (`lead` first) landing at each of `landings` (frames), turned to the heading a step
    later (the last two steps: to the final heading); a foot pushes off (2 frames, `push_pitch`)
    `swing_frames` before it lands again and lands toe first (1 frame, `land_pitch`). knee / step_knee: the
    stance knee functions of the standing feet and of the steps; the last stances last to the end."""
    num_frames = len(heading)
    trail = "right" if lead == "left" else "left"
    stances = {}
    for foot in SIDES:
        x, z = place_foot(0.0, foot, half_width, ankle_back)
        stances[foot] = [Stance(0, 0, x, z, SIGN[foot] * 0.06, knee=knee)]
    for k in range(len(landings)):
        foot = lead if k % 2 == 0 else trail
        previous = stances[foot][-1]
        previous.off = int(round(landings[k] - swing_frames))
        previous.push_frames, previous.push_pitch = 2, push_pitch
        target = heading[min(int(round(landings[k] + step_frames)), num_frames - 1)] if k < len(landings) - 2 \
            else heading[-1]
        x, z = place_foot(target, foot, half_width, ankle_back)
        stances[foot].append(Stance(int(round(landings[k])), 0, x, z, target + SIGN[foot] * 0.06, land_frames=1,
                                    land_pitch=land_pitch, knee=step_knee))
    for foot in SIDES:
        stances[foot][-1].off = num_frames - 1
    return stances


def ease(progress):
    """0 -> 1, smooth start and stop with a steady middle (a smoothstep of a stretched ramp)."""
    p = np.clip(np.asarray(progress, np.float64), 0.0, 1.0)
    ramp = 0.25
    # velocity: smooth rise over `ramp`, flat, smooth fall; integrated and normalised
    t = np.linspace(0, 1, 401)
    v = smoothstep(t / ramp) * smoothstep((1 - t) / ramp)
    area = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
    return np.interp(p, t, area / area[-1])
