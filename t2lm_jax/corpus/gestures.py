"""In-place and upper-body action families of the starter corpus (contract: FAMILIES.md).

Each generator `fn(rng, body) -> ActionSample` draws its parameters and timing from `rng` and
writes a `PoseTrack` facing +z (heading 0). Both feet stay planted (the kicking foot is lifted
during a kick); leg poses that move while both feet are planted are left-right symmetric and keep
the feet flat (ankle dorsiflexion = knee flexion - thigh angle), so the realiser never has to make a
foot slide. Every clip starts and ends calm, with smooth ramps in and out of the action.

Arm poses are 4-vectors (shoulder flexion, shoulder abduction, shoulder outward twist, elbow
flexion) in radians, blended per frame; a few target poses (clapping hands, punching fists) are
found by a small inverse kinematics solve on the given body so that hands meet where they should.
"""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np
from scipy.optimize import least_squares

from t2lm_jax.corpus.body import (
    FPS,
    HEAD,
    L_ANKLE,
    L_FOOT,
    L_HIP,
    L_SHOULDER,
    L_WRIST,
    NECK,
    R_ANKLE,
    R_FOOT,
    R_HIP,
    R_SHOULDER,
    R_WRIST,
    ActionSample,
    Body,
    PoseTrack,
    body_frame_joints,
    smoothstep,
)

DEG = np.pi / 180.0
MAX_FRAMES = 196
MIN_FRAMES = 41  # features have T - 1 frames; HumanML3D's reader keeps 40 or more
_WRIST = {"left": L_WRIST, "right": R_WRIST}
_SHOULDER_JOINT = {"left": L_SHOULDER, "right": R_SHOULDER}
_OTHER = {"left": "right", "right": "left"}
_SIGN = {"left": 1.0, "right": -1.0}  # body-frame x of each side (x is the body's left)


# --- small building blocks ------------------------------------------------------------------------


def _frames(rng: np.random.Generator, low_s: float, high_s: float) -> int:
    """A duration drawn uniformly in [low_s, high_s] seconds, in whole frames (at least 1)."""
    return max(1, int(round(rng.uniform(low_s, high_s) * FPS)))


def _keys(num_frames: int, keys: Sequence[tuple[float, object]]) -> np.ndarray:
    """[T, ...] values through (frame, value) keys, smoothstep between keys (zero speed at each key).

    Held at the first value before the first key and at the last value after the last one.
    """
    t = np.arange(num_frames, dtype=np.float64)
    first = np.asarray(keys[0][1], np.float64)
    out = np.broadcast_to(first, (num_frames,) + first.shape).copy()
    for (f0, v0), (f1, v1) in zip(keys[:-1], keys[1:]):
        v0, v1 = np.asarray(v0, np.float64), np.asarray(v1, np.float64)
        weight = smoothstep((t - f0) / max(f1 - f0, 1e-9)).reshape((-1,) + (1,) * first.ndim)
        later = t >= f0
        out[later] = (v0 + (v1 - v0) * weight)[later]
    return out


def _plateau(num_frames: int, start: float, full: float, stop: float, end: float) -> np.ndarray:
    """[T] 0 before `start`, smooth rise to 1 at `full`, 1 until `stop`, smooth fall to 0 at `end`."""
    return _keys(num_frames, [(start, 0.0), (full, 1.0), (stop, 1.0), (end, 0.0)])


def _fit_length(durations: dict, fixed: Sequence[str] = (), limit: int = MAX_FRAMES - 4) -> dict:
    """Scales the non-fixed durations (frames) down so that they sum to at most `limit`."""
    total = sum(durations.values())
    if total <= limit:
        return durations
    fixed_total = sum(durations[k] for k in fixed)
    scale = (limit - fixed_total) / max(total - fixed_total, 1)
    return {k: (v if k in fixed else max(1, int(np.floor(v * scale)))) for k, v in durations.items()}


def _apply_arm(track: PoseTrack, side: str, pose) -> None:
    """Adds arm pose(s) [..., 4] = (shoulder flex, abduct, outward twist, elbow flex) to one arm."""
    pose = np.asarray(pose, np.float64)
    track.shoulder_flex(side, pose[..., 0])
    track.shoulder_abduct(side, pose[..., 1])
    track.shoulder_twist(side, pose[..., 2])
    track.elbow_flex(side, pose[..., 3])


def _apply_legs(track: PoseTrack, thigh, knee, tilt=0.0, sides: Sequence[str] = ("left", "right")) -> None:
    """Both legs (symmetric) with flat feet: thigh angle forward of vertical in the world, knee
    flexion, and a forward pelvis tilt (trunk lean from the hips) that the hips compensate."""
    thigh, knee, tilt = (np.asarray(v, np.float64) for v in (thigh, knee, tilt))
    track.pelvis_tilt(tilt)
    for side in sides:
        track.hip_flex(side, thigh + tilt)
        track.knee_flex(side, knee)
        track.ankle_flex(side, knee - thigh)


def _shift_hips(track: PoseTrack, angle) -> None:
    """Both legs tilt together in the frontal plane so the pelvis moves to the body's left
    (positive angle, radians) over planted feet; the ankles roll back so the feet stay flat."""
    angle = np.asarray(angle, np.float64)
    for joint_hip, joint_ankle in ((L_HIP, L_ANKLE), (R_HIP, R_ANKLE)):
        track.angles[:, joint_hip, 2] -= angle
        track.angles[:, joint_ankle, 2] += angle


def _rest_arm(rng: np.random.Generator) -> np.ndarray:
    """A relaxed hanging arm: a little abduction and elbow bend."""
    return np.array([rng.uniform(0, 6), rng.uniform(2, 6), 0.0, rng.uniform(6, 14)]) * DEG


def _rest_joints(body: Body) -> np.ndarray:
    """[22, 3] standing rest pose, pelvis at the origin, facing +z."""
    return body_frame_joints(PoseTrack.standing(1), body)[0]


def _solve_arm(body: Body, side: str, target, guess, lower, upper, base: np.ndarray | None = None,
               regularise: float = 0.03) -> np.ndarray:
    """Arm pose (4,) putting the wrist at `target` (body frame, pelvis at origin), near `guess`."""
    track = PoseTrack.standing(1)
    if base is not None:
        track.angles[0] = base
    guess = np.clip(np.asarray(guess, np.float64), lower, upper)

    def residual(pose):
        trial = track.copy()
        _apply_arm(trial, side, pose)
        wrist = body_frame_joints(trial, body)[0, _WRIST[side]]
        return np.concatenate([wrist - target, regularise * (pose - guess)])

    return least_squares(residual, guess, bounds=(lower, upper), xtol=1e-10, ftol=1e-10).x


def _checked_length(num_frames: int) -> int:
    """The clip length, asserted to be within the corpus range (an internal invariant)."""
    if not MIN_FRAMES <= num_frames <= MAX_FRAMES:
        raise AssertionError(f"clip length {num_frames} outside {MIN_FRAMES}..{MAX_FRAMES}")
    return num_frames


# --- families -------------------------------------------------------------------------------------


def squat(rng: np.random.Generator, body: Body) -> ActionSample:
    """Squats in place, heels down, hips back, trunk leaning forward.

    params: count int 1..3, depth {"shallow","deep"}, arms {"forward","down"} (arms reach forward
    as the body goes down, or stay hanging at the sides).
    """
    count = int(rng.integers(1, 4))
    depth = str(rng.choice(["shallow", "deep"]))
    arms = str(rng.choice(["forward", "down"]))
    if depth == "deep":
        knee = rng.uniform(110, 125) * DEG
        thigh = knee - rng.uniform(28, 35) * DEG  # shin forward 28..35 deg: knees over the toes
        lean = rng.uniform(35, 45) * DEG
    else:
        knee = rng.uniform(50, 65) * DEG
        thigh = knee - rng.uniform(12, 18) * DEG
        lean = rng.uniform(14, 22) * DEG
    d = {"start": _frames(rng, 0.4, 0.8)}
    reps = []
    for i in range(count):
        reps.append((_frames(rng, 0.8, 1.2), _frames(rng, 0.1, 0.4), _frames(rng, 0.8, 1.1),
                     _frames(rng, 0.2, 0.5) if i < count - 1 else 0))
    for i, (down, hold, up, pause) in enumerate(reps):
        d.update({f"down{i}": down, f"hold{i}": hold, f"up{i}": up, f"pause{i}": pause})
    d["end"] = _frames(rng, 0.4, 0.8)
    d = _fit_length(d, fixed=("start", "end"))
    num_frames = _checked_length(sum(d.values()))

    keys = [(0, 0.0)]
    t = d["start"]
    for i in range(count):
        keys += [(t, 0.0), (t + d[f"down{i}"], 1.0)]
        t += d[f"down{i}"] + d[f"hold{i}"]
        keys += [(t, 1.0), (t + d[f"up{i}"], 0.0)]
        t += d[f"up{i}"] + d[f"pause{i}"]
    s = _keys(num_frames, keys)  # 0 standing .. 1 at the bottom
    track = PoseTrack.standing(num_frames)
    # Knees lead, the trunk lean follows slightly behind on the way down.
    trunk = lean * s ** 1.3
    spine = rng.uniform(4, 10) * DEG * s
    _apply_legs(track, thigh * s, knee * s, trunk)
    track.spine_flex(spine)
    track.neck_flex(-0.5 * trunk)  # eyes stay forward
    rest = _rest_arm(rng)
    # Shoulder flexion is relative to the trunk: world arm angle = flexion - trunk lean.
    if arms == "forward":  # arms straight out in front, about horizontal in the world
        world = rng.uniform(80, 92) * DEG * s ** 0.8
        elbow = rest[3] + (5 * DEG - rest[3]) * s
    else:  # arms hang, a little forward of vertical
        world = rng.uniform(5, 15) * DEG * s
        elbow = rest[3] + 8 * DEG * s
    for side in ("left", "right"):
        pose = np.zeros((num_frames, 4)) + rest
        pose[:, 0] = rest[0] + world + trunk + spine
        pose[:, 1] = rest[1] + 6 * DEG * s
        pose[:, 3] = elbow
        _apply_arm(track, side, pose)
    return ActionSample("squat", {"count": count, "depth": depth, "arms": arms}, track)


def sit(rng: np.random.Generator, body: Body) -> ActionSample:
    """Sitting down on / standing up from an unseen chair (thighs about horizontal when seated).

    params: kind {"sit_down","stand_up","sit_down_and_stand_up"} ("stand_up" starts seated,
    "sit_down" ends seated).
    """
    kind = str(rng.choice(["sit_down", "stand_up", "sit_down_and_stand_up"]))
    seat_thigh = rng.uniform(84, 96) * DEG
    seat_knee = seat_thigh + rng.uniform(0, 10) * DEG  # shins about vertical
    seat_lean = rng.uniform(8, 16) * DEG
    move_lean = rng.uniform(30, 40) * DEG  # extra forward lean while the hips travel
    d = {"start": _frames(rng, 0.4, 0.9)}
    if kind in ("sit_down", "sit_down_and_stand_up"):
        d["down"] = _frames(rng, 1.2, 1.7)
    d["hold"] = _frames(rng, 0.8, 1.8)
    if kind in ("stand_up", "sit_down_and_stand_up"):
        d["up"] = _frames(rng, 1.2, 1.7)
    d["end"] = _frames(rng, 0.4, 0.9)
    num_frames = _checked_length(sum(d.values()))
    t = np.arange(num_frames, dtype=np.float64)

    seated = np.zeros(num_frames)  # 0 standing .. 1 seated (legs)
    lean = np.zeros(num_frames)    # extra lean bump while moving
    knee_forward = np.zeros(num_frames)
    cursor = d["start"]
    keys = [(0, 0.0 if kind != "stand_up" else 1.0)]
    if "down" in d:
        n = d["down"]
        keys += [(cursor, 0.0), (cursor + n, 1.0)]
        # Going down: lean builds as the hips move back, peaks just before the seat, eases back.
        lean += np.interp(t, [cursor, cursor + 0.65 * n, cursor + n + 0.4 * d["hold"]], [0, 1, 0], 0, 0)
        knee_forward += np.interp(t, [cursor, cursor + 0.5 * n, cursor + n], [0, 1, 0], 0, 0)
        cursor += n
    cursor += d["hold"]
    if "up" in d:
        n = d["up"]
        # Standing up: lean forward first (nose over toes), then the legs extend.
        lean_start = cursor
        cursor += int(0.3 * n)
        keys += [(cursor, 1.0), (lean_start + n, 0.0)]
        lean += np.interp(t, [lean_start, cursor + 0.1 * n, lean_start + n], [0, 1, 0], 0, 0)
        knee_forward += np.interp(t, [cursor, cursor + 0.35 * n, lean_start + n], [0, 1, 0], 0, 0)
        cursor = lean_start + n
    seated = _keys(num_frames, keys)
    lean = smoothstep(lean)
    knee_forward = smoothstep(knee_forward)

    track = PoseTrack.standing(num_frames)
    trunk = seat_lean * seated + move_lean * lean
    knee = seat_knee * seated + rng.uniform(12, 20) * DEG * knee_forward
    _apply_legs(track, seat_thigh * seated, knee, trunk)
    track.spine_flex(rng.uniform(4, 10) * DEG * (seated + lean) / 2)
    track.neck_flex(-0.45 * trunk)
    rest = _rest_arm(rng)
    # Arms reach a little forward for balance while moving, hands on the thighs when seated.
    on_thighs = np.array([rng.uniform(30, 40), rng.uniform(4, 10), 0, rng.uniform(45, 60)]) * DEG
    reach = np.array([move_lean + rng.uniform(0, 15) * DEG, 0, 0, 0])  # with the lean, hands forward
    for side in ("left", "right"):
        pose = rest + (on_thighs - rest) * seated[:, None] + reach * lean[:, None]
        _apply_arm(track, side, pose)
    return ActionSample("sit", {"kind": kind}, track)


def wave(rng: np.random.Generator, body: Body) -> ActionSample:
    """Waving a raised hand (or both) side to side: upper arm out and up, elbow bent, forearm up.

    params: hand {"left","right","both"}, count int 2..5 (side-to-side waves).
    """
    hand = str(rng.choice(["left", "right", "both"]))
    count = int(rng.integers(2, 6))
    period = FPS / rng.uniform(1.4, 2.0)  # frames per wave
    d = {"start": _frames(rng, 0.3, 0.7), "raise": _frames(rng, 0.5, 0.8),
         "wave": int(round(count * period)), "lower": _frames(rng, 0.5, 0.8), "end": _frames(rng, 0.3, 0.7)}
    num_frames = _checked_length(sum(d.values()))
    t = np.arange(num_frames, dtype=np.float64)
    w0 = d["start"] + d["raise"]
    w1 = w0 + d["wave"]
    up = _plateau(num_frames, d["start"], w0, w1, w1 + d["lower"])
    lead = _plateau(num_frames, d["start"], w0 - 0.35 * d["raise"], w1 + 0.35 * d["lower"], w1 + d["lower"])
    # Oscillation: whole cycles between w0 and w1, faded in and out over a quarter wave.
    fade = _plateau(num_frames, w0 - 0.1 * period, w0 + 0.25 * period, w1 - 0.25 * period, w1 + 0.1 * period)
    swing = np.sin(2 * np.pi * (t - w0) / period) * fade
    abduct = rng.uniform(100, 125) * DEG
    raised = np.array([rng.uniform(5, 20) * DEG, abduct, rng.uniform(80, 95) * DEG,
                       np.clip(178 * DEG - abduct + rng.uniform(-6, 6) * DEG, 55 * DEG, 85 * DEG)])
    amplitude = rng.uniform(15, 25) * DEG
    rest = _rest_arm(rng)
    track = PoseTrack.standing(num_frames)
    sides = ("left", "right") if hand == "both" else (hand,)
    for side in ("left", "right"):
        if side in sides:
            pose = rest + (raised - rest) * up[:, None]
            # The elbow bends and the arm turns out early in the raise: the hand comes up first.
            pose[:, 2:] = rest[2:] + (raised[2:] - rest[2:]) * lead[:, None]
            pose[:, 3] += amplitude * swing
            pose[:, 1] += 0.25 * amplitude * swing
        else:
            pose = np.broadcast_to(rest, (num_frames, 4))
        _apply_arm(track, side, pose)
    if hand != "both":  # the trunk leans a touch away from the raised arm
        track.spine_side(-_SIGN[hand] * rng.uniform(2, 5) * DEG * up)
        track.neck_flex(rng.uniform(-6, 0) * DEG * up)
    return ActionSample("wave", {"hand": hand, "count": count}, track)


def raise_arms(rng: np.random.Generator, body: Body) -> ActionSample:
    """Raising one or both arms (straight, elbow nearly locked), holding, lowering.

    params: arms {"left","right","both"}, direction {"up","forward","sideways"}, count int 1..2.
    """
    arms = str(rng.choice(["left", "right", "both"]))
    direction = str(rng.choice(["up", "forward", "sideways"]))
    count = int(rng.integers(1, 3))
    d = {"start": _frames(rng, 0.3, 0.8)}
    for i in range(count):
        d[f"raise{i}"] = _frames(rng, 0.6, 1.0)
        d[f"hold{i}"] = _frames(rng, 0.3, 1.0)
        d[f"lower{i}"] = _frames(rng, 0.6, 1.0)
        d[f"pause{i}"] = _frames(rng, 0.2, 0.5) if i < count - 1 else 0
    d["end"] = _frames(rng, 0.3, 0.8)
    num_frames = _checked_length(sum(d.values()))
    keys = [(0, 0.0)]
    cursor = d["start"]
    for i in range(count):
        keys += [(cursor, 0.0), (cursor + d[f"raise{i}"], 1.0)]
        cursor += d[f"raise{i}"] + d[f"hold{i}"]
        keys += [(cursor, 1.0), (cursor + d[f"lower{i}"], 0.0)]
        cursor += d[f"lower{i}"] + d[f"pause{i}"]
    s = _keys(num_frames, keys)
    elbow = rng.uniform(3, 10) * DEG
    if direction == "up":
        target = np.array([rng.uniform(165, 178) * DEG, rng.uniform(5, 12) * DEG, 0.0, elbow])
    elif direction == "forward":
        target = np.array([rng.uniform(85, 95) * DEG, rng.uniform(0, 6) * DEG, 0.0, elbow])
    else:
        target = np.array([rng.uniform(0, 10) * DEG, rng.uniform(85, 95) * DEG, 0.0, elbow])
    rest = _rest_arm(rng)
    track = PoseTrack.standing(num_frames)
    sides = ("left", "right") if arms == "both" else (arms,)
    for side in ("left", "right"):
        pose = rest + (target - rest) * s[:, None] if side in sides else np.broadcast_to(rest, (num_frames, 4))
        _apply_arm(track, side, pose)
    if direction == "up":
        track.neck_flex(-rng.uniform(5, 15) * DEG * s)  # looks up a little
        track.spine_flex(-rng.uniform(2, 6) * DEG * s)
    if arms != "both" and direction == "sideways":
        track.spine_side(-_SIGN[arms] * rng.uniform(2, 4) * DEG * s)
    return ActionSample("raise_arms", {"arms": arms, "direction": direction, "count": count}, track)


def clap(rng: np.random.Generator, body: Body) -> ActionSample:
    """Clapping: the hands come together in front of the chest (or above the head) `count` times.

    params: count int 2..8, position {"front","overhead"}.
    """
    count = int(rng.integers(2, 9))
    position = str(rng.choice(["front", "overhead"]))
    period = FPS / rng.uniform(2.0, 3.0)  # frames per clap
    d = {"start": _frames(rng, 0.3, 0.7), "raise": _frames(rng, 0.5, 0.8),
         "clap": int(round(count * period)), "lower": _frames(rng, 0.5, 0.8), "end": _frames(rng, 0.3, 0.7)}
    num_frames = _checked_length(sum(d.values()))
    t = np.arange(num_frames, dtype=np.float64)
    rest_joints = _rest_joints(body)
    shoulder_y = rest_joints[L_SHOULDER, 1]
    arm = np.linalg.norm(rest_joints[L_SHOULDER] - rest_joints[L_WRIST])
    contact_x = rng.uniform(0.025, 0.035)  # wrist centres; the hands fill the gap
    open_x = rng.uniform(0.12, 0.17)
    if position == "front":
        height = shoulder_y - rng.uniform(0.08, 0.16)
        forward = rest_joints[NECK, 2] + rng.uniform(0.28, 0.34) * arm / 0.53
        closed_target = np.array([contact_x, height, forward])
        open_target = np.array([open_x, height - 0.02, forward - 0.04])
        guess = np.array([50, 20, -40, 80]) * DEG
    else:
        height = rest_joints[HEAD, 1] + rng.uniform(0.2, 0.28) * arm / 0.53
        forward = rest_joints[NECK, 2] + rng.uniform(0.05, 0.12)
        closed_target = np.array([contact_x, height, forward])
        open_target = np.array([open_x + 0.03, height - 0.03, forward])
        guess = np.array([150, 20, 0, 40]) * DEG
    lower = np.array([-10, -10, -90, 0]) * DEG
    upper = np.array([180, 120, 90, 150]) * DEG
    poses = {}
    for side in ("left", "right"):
        mirror = np.array([_SIGN[side], 1.0, 1.0])
        closed = _solve_arm(body, side, closed_target * mirror, guess, lower, upper)
        # Opening stays close to the clapping pose: the forearms swing apart.
        poses[side] = (closed, _solve_arm(body, side, open_target * mirror, closed, lower, upper, regularise=0.1))
    c0 = d["start"] + d["raise"]
    c1 = c0 + d["clap"]
    ready = _plateau(num_frames, d["start"], c0, c1, c1 + d["lower"])
    phase = np.clip((t - c0) / period, 0, count)
    together = np.sin(np.pi * phase) ** 2  # 1 at each clap (phase k + 1/2)
    rest = _rest_arm(rng)
    track = PoseTrack.standing(num_frames)
    for side in ("left", "right"):
        closed, opened = poses[side]
        hands = opened + (closed - opened) * together[:, None]
        _apply_arm(track, side, rest + (hands - rest) * ready[:, None])
    if position == "overhead":
        track.neck_flex(-rng.uniform(5, 12) * DEG * ready)
    else:
        track.neck_flex(rng.uniform(3, 10) * DEG * ready)
    return ActionSample("clap", {"count": count, "position": position}, track)


def punch(rng: np.random.Generator, body: Body) -> ActionSample:
    """Straight punches from a guard: fast extension (0.15-0.25 s) with the trunk turning into it.

    params: hand {"left","right","alternate"} (alternate starts with a random hand), count int 1..6
    (2..6 for alternate).
    Extra: _strike_start, _strike_end (frames of the first extension start / last retraction end).
    """
    hand = str(rng.choice(["left", "right", "alternate"]))
    count = int(rng.integers(2 if hand == "alternate" else 1, 7))
    first = str(rng.choice(["left", "right"])) if hand == "alternate" else hand
    rest_joints = _rest_joints(body)
    arm = np.linalg.norm(rest_joints[L_SHOULDER] - rest_joints[L_WRIST])
    shoulder = rest_joints[L_SHOULDER]
    guard_target = np.array([rng.uniform(0.1, 0.14), rest_joints[NECK, 1] - rng.uniform(0.0, 0.05),
                             shoulder[2] + rng.uniform(0.2, 0.26)])
    # The trunk turns into the punch (a right punch turns the upper body to the left); the fist
    # goes straight out to the centre line in front of the chest, the arm nearly straight.
    twist = rng.uniform(10, 18) * DEG
    across = rng.uniform(0.0, 0.06)
    drop = rng.uniform(-0.04, 0.04)
    lower = np.array([-10, -10, -90, 0]) * DEG
    upper = np.array([170, 90, 90, 150]) * DEG
    poses = {}
    for side in ("left", "right"):
        mirror = np.array([_SIGN[side], 1.0, 1.0])
        guard = _solve_arm(body, side, guard_target * mirror, np.array([40, 20, -20, 120]) * DEG, lower, upper)
        turned = PoseTrack.standing(1)
        turned.spine_twist(-_SIGN[side] * twist)
        shoulder = body_frame_joints(turned, body)[0, _SHOULDER_JOINT[side]]
        sideways = _SIGN[side] * across - shoulder[0]
        ahead = np.sqrt((0.96 * arm) ** 2 - sideways ** 2 - drop ** 2)
        target = shoulder + np.array([sideways, drop, ahead])
        strike = _solve_arm(body, side, target, np.array([85, 8, -10, 5]) * DEG, lower, upper,
                            base=turned.angles[0])
        poses[side] = (guard, strike)
    d = {"start": _frames(rng, 0.3, 0.6), "guard": _frames(rng, 0.5, 0.7)}
    strikes = []
    for i in range(count):
        extend, hold, retract = int(rng.integers(3, 6)), int(rng.integers(0, 2)), int(rng.integers(5, 8))
        pause = _frames(rng, 0.1, 0.35) if i < count - 1 else _frames(rng, 0.2, 0.4)
        strikes.append((extend, hold, retract, pause))
        d[f"strike{i}"] = extend + hold + retract + pause
    d["lower"] = _frames(rng, 0.5, 0.7)
    d["end"] = _frames(rng, 0.3, 0.6)
    num_frames = _checked_length(sum(d.values()))
    g0 = d["start"]
    s0 = g0 + d["guard"]
    s1 = s0 + sum(d[f"strike{i}"] for i in range(count))
    guard = _plateau(num_frames, g0, s0, s1, s1 + d["lower"])
    extension = {"left": np.zeros(num_frames), "right": np.zeros(num_frames)}
    cursor = s0
    strike_end = s0
    for i, (extend, hold, retract, pause) in enumerate(strikes):
        side = first if (hand != "alternate" or i % 2 == 0) else _OTHER[first]
        extension[side] += _keys(num_frames, [(cursor, 0.0), (cursor + extend, 1.0),
                                              (cursor + extend + hold, 1.0), (cursor + extend + hold + retract, 0.0)])
        strike_end = cursor + extend + hold + retract
        cursor += extend + hold + retract + pause
    rest = _rest_arm(rng)
    track = PoseTrack.standing(num_frames)
    for side in ("left", "right"):
        g, strike = poses[side]
        fist = g + (strike - g) * extension[side][:, None]
        _apply_arm(track, side, rest + (fist - rest) * guard[:, None])
    track.spine_twist(twist * (extension["right"] - extension["left"]))
    track.collar_raise("left", rng.uniform(3, 8) * DEG * guard)
    track.collar_raise("right", rng.uniform(3, 8) * DEG * guard)
    # A ready stance: knees softly bent, chin down a little.
    bend = rng.uniform(8, 15) * DEG * guard
    _apply_legs(track, 0.4 * bend, bend, 0.3 * bend)
    track.neck_flex(rng.uniform(5, 10) * DEG * guard)
    params = {"hand": hand, "count": count, "_strike_start": int(s0), "_strike_end": int(strike_end)}
    return ActionSample("punch", params, track)


def kick(rng: np.random.Generator, body: Body) -> ActionSample:
    """Kicks with one leg: weight onto the stance leg, chamber (knee up), snap the knee out, back.

    params: leg {"left","right"} (the kicking leg), count int 1..3, height {"low","high"},
    direction {"forward","side"} (side kicks lift the leg out sideways, the trunk leans away).
    """
    leg = str(rng.choice(["left", "right"]))
    count = int(rng.integers(1, 4))
    height = str(rng.choice(["low", "high"]))
    direction = str(rng.choice(["forward", "side"]))
    stance = _OTHER[leg]
    d = {"start": _frames(rng, 0.3, 0.6), "shift": _frames(rng, 0.4, 0.6)}
    kicks = []
    for i in range(count):
        kicks.append((_frames(rng, 0.25, 0.35), _frames(rng, 0.2, 0.3), _frames(rng, 0.2, 0.3),
                      _frames(rng, 0.25, 0.35), _frames(rng, 0.15, 0.35)))
        d[f"kick{i}"] = sum(kicks[-1])
    d["unshift"] = _frames(rng, 0.4, 0.6)
    d["end"] = _frames(rng, 0.3, 0.6)
    num_frames = _checked_length(sum(d.values()))
    k0 = d["start"] + d["shift"]
    k1 = k0 + sum(d[f"kick{i}"] for i in range(count))
    ready = _plateau(num_frames, d["start"], k0, k1, k1 + d["unshift"])

    if direction == "forward":
        flex = (rng.uniform(45, 55) if height == "low" else rng.uniform(75, 90)) * DEG
        abduct = rng.uniform(0, 5) * DEG
        chamber = np.array([0.8 * flex, abduct, rng.uniform(85, 100) * DEG])
        extended = np.array([flex, abduct, rng.uniform(5, 15) * DEG])
    else:
        abduct = (rng.uniform(40, 48) if height == "low" else rng.uniform(60, 72)) * DEG
        flex = rng.uniform(10, 20) * DEG
        # Chamber: knee up and out, the foot tucked under it (lower for a low kick).
        tuck = rng.uniform(0.6, 0.7) if height == "low" else rng.uniform(0.9, 1.05)
        chamber = np.array([rng.uniform(40, 50) * DEG * tuck, 0.6 * abduct, rng.uniform(85, 95) * DEG * tuck])
        extended = np.array([flex, abduct, rng.uniform(5, 15) * DEG])
    # (hip flex, hip abduct, knee flex) of the kicking leg, 0 on the floor.
    leg_pose = np.zeros((num_frames, 3))
    air = np.zeros(num_frames)
    point = np.zeros(num_frames)
    cursor = k0
    flat_keys = [(0, 1.0)]  # 1 where the kicking foot is near the floor: kept flat, no toe dip
    for lift, snap, back, down, pause in kicks:
        a, b, c, e = cursor, cursor + lift, cursor + lift + snap, cursor + lift + snap + back
        f = e + down
        leg_pose += _keys(num_frames, [(a, np.zeros(3)), (b, chamber), (c, extended), (e, chamber), (f, np.zeros(3))])
        point += _keys(num_frames, [(a + 0.5 * lift, 0.0), (c, 1.0), (e, 0.5), (f - 0.5 * down, 0.0)])
        air[a + 1:f] = 1.0
        flat_keys += [(a, 1.0), (a + 0.6 * lift, 0.0), (f - 0.6 * down, 0.0), (f, 1.0)]
        cursor = f + pause

    track = PoseTrack.standing(num_frames)
    # Weight shift: both legs tilt so that the pelvis comes over the stance foot; knees soft.
    _shift_hips(track, _SIGN[stance] * rng.uniform(5, 7) * DEG * ready)
    bend = rng.uniform(8, 14) * DEG * ready
    _apply_legs(track, 0.5 * bend, bend)
    track.hip_flex(leg, leg_pose[:, 0])
    track.hip_abduct(leg, leg_pose[:, 1])
    track.knee_flex(leg, leg_pose[:, 2])
    track.ankle_flex(leg, -rng.uniform(15, 30) * DEG * point)
    track.ankle_flex(leg, (leg_pose[:, 2] - leg_pose[:, 0]) * _keys(num_frames, flat_keys))
    track.planted[:, 0 if leg == "left" else 1] = 1.0 - air
    effort = np.clip(leg_pose[:, 0] / max(flex, 1e-6), 0, 1) if direction == "forward" else \
        np.clip(leg_pose[:, 1] / abduct, 0, 1)
    if direction == "forward":
        track.spine_flex(-rng.uniform(5, 12) * DEG * effort * (1.0 if height == "high" else 0.5))
    else:
        track.spine_side(_SIGN[stance] * rng.uniform(15, 25) * DEG * effort)
    # Arms in a loose guard for balance.
    rest = _rest_arm(rng)
    guard = np.array([rng.uniform(20, 35), rng.uniform(15, 25), 0, rng.uniform(60, 90)]) * DEG
    for side in ("left", "right"):
        balance = np.array([0, 15 * DEG, 0, 0]) if (direction == "side" and side == stance) else np.zeros(4)
        _apply_arm(track, side, rest + (guard - rest) * ready[:, None] + balance * effort[:, None])
    params = {"leg": leg, "count": count, "height": height, "direction": direction}
    return ActionSample("kick", params, track)


def bow(rng: np.random.Generator, body: Body) -> ActionSample:
    """Bowing from the hips, back and head following, arms along the body.

    params: depth {"slight","deep"}, count int 1..2.
    """
    depth = str(rng.choice(["slight", "deep"]))
    count = int(rng.integers(1, 3))
    if depth == "slight":
        tilt, spine, neck = rng.uniform(12, 20) * DEG, rng.uniform(5, 10) * DEG, rng.uniform(8, 15) * DEG
    else:
        tilt, spine, neck = rng.uniform(45, 60) * DEG, rng.uniform(12, 20) * DEG, rng.uniform(5, 12) * DEG
    d = {"start": _frames(rng, 0.4, 0.8)}
    for i in range(count):
        d[f"down{i}"] = _frames(rng, 0.7, 1.1)
        d[f"hold{i}"] = _frames(rng, 0.3, 0.9)
        d[f"up{i}"] = _frames(rng, 0.7, 1.1)
        d[f"pause{i}"] = _frames(rng, 0.2, 0.5) if i < count - 1 else 0
    d["end"] = _frames(rng, 0.4, 0.8)
    num_frames = _checked_length(sum(d.values()))
    keys = [(0, 0.0)]
    cursor = d["start"]
    for i in range(count):
        keys += [(cursor, 0.0), (cursor + d[f"down{i}"], 1.0)]
        cursor += d[f"down{i}"] + d[f"hold{i}"]
        keys += [(cursor, 1.0), (cursor + d[f"up{i}"], 0.0)]
        cursor += d[f"up{i}"] + d[f"pause{i}"]
    s = _keys(num_frames, keys)
    track = PoseTrack.standing(num_frames)
    back = (tilt / (60 * DEG)) * rng.uniform(3, 6) * DEG  # hips go back a little to balance
    _apply_legs(track, -back * s, rng.uniform(0, 4) * DEG * s, tilt * s)
    track.spine_flex(spine * s)
    track.neck_flex(neck * s)
    rest = _rest_arm(rng)
    hang = np.array([0.25 * tilt, 0, 0, 5 * DEG])
    for side in ("left", "right"):
        _apply_arm(track, side, rest + hang * s[:, None])
    return ActionSample("bow", {"depth": depth, "count": count}, track)


def stretch(rng: np.random.Generator, body: Body) -> ActionSample:
    """Stretching: arms overhead, a side bend with the arms overhead, or a toe touch.

    params: kind {"arms_up","side_bend","toe_touch"}, side {"left","right",None} (the side bent
    towards; side_bend only, None otherwise).
    """
    kind = str(rng.choice(["arms_up", "side_bend", "toe_touch"]))
    side = str(rng.choice(["left", "right"])) if kind == "side_bend" else None
    d = {"start": _frames(rng, 0.4, 0.8), "in": _frames(rng, 0.9, 1.4), "hold": _frames(rng, 1.0, 2.2),
         "out": _frames(rng, 0.9, 1.4), "end": _frames(rng, 0.4, 0.8)}
    if kind == "side_bend":
        d["arms"] = _frames(rng, 0.6, 0.9)  # arms go up before and come down after the bend
    num_frames = _checked_length(sum(d.values()) + d.get("arms", 0))
    rest = _rest_arm(rng)
    track = PoseTrack.standing(num_frames)
    a0 = d["start"]
    if kind == "side_bend":
        b0 = a0 + d["arms"]
        b1 = b0 + d["in"] + d["hold"] + d["out"]
        arms_up = _plateau(num_frames, a0, b0, b1, b1 + d["arms"])
        bend = _plateau(num_frames, b0, b0 + d["in"], b0 + d["in"] + d["hold"], b1)
    else:
        arms_up = bend = _plateau(num_frames, a0, a0 + d["in"], a0 + d["in"] + d["hold"],
                                  a0 + d["in"] + d["hold"] + d["out"])
    if kind in ("arms_up", "side_bend"):
        overhead = np.array([rng.uniform(165, 178), rng.uniform(8, 15), 0, rng.uniform(5, 15)]) * DEG
        for arm_side in ("left", "right"):
            _apply_arm(track, arm_side, rest + (overhead - rest) * arms_up[:, None])
            track.collar_raise(arm_side, rng.uniform(8, 15) * DEG * arms_up)  # reaching up
        if kind == "arms_up":
            track.spine_flex(-rng.uniform(5, 10) * DEG * arms_up)
            track.neck_flex(-rng.uniform(10, 20) * DEG * arms_up)
        else:
            lateral = _SIGN[side] * rng.uniform(25, 35) * DEG
            track.spine_side(lateral * bend)
            # The hips shift the other way a little (both legs tilt together).
            _shift_hips(track, -lateral * 0.12 * bend)
            track.neck_flex(-rng.uniform(0, 8) * DEG * bend)
    else:
        tilt = rng.uniform(100, 110) * DEG
        spine = rng.uniform(45, 55) * DEG
        bottom = PoseTrack.standing(1)
        legs = (-rng.uniform(6, 10) * DEG, rng.uniform(0, 8) * DEG)  # hips back, knees nearly straight
        neck = rng.uniform(0, 10) * DEG
        for part in (track, bottom):
            weight = bend if part is track else 1.0
            _apply_legs(part, legs[0] * weight, legs[1] * weight, tilt * weight)
            part.spine_flex(spine * weight)
            part.neck_flex(neck * weight)
        # Fingertips to the toes: the wrists end a hand's length above the toes.
        toes = body_frame_joints(bottom, body)[0]
        reach = {}
        for arm_side in ("left", "right"):
            foot = toes[L_FOOT if arm_side == "left" else R_FOOT]
            target = foot + np.array([-_SIGN[arm_side] * 0.02, rng.uniform(0.1, 0.16), rng.uniform(-0.04, 0.0)])
            reach[arm_side] = _solve_arm(body, arm_side, target, np.array([tilt + spine, 5 * DEG, 0, 5 * DEG]),
                                         np.array([0, -10, -30, 0]) * DEG, np.array([200, 30, 30, 40]) * DEG,
                                         base=bottom.angles[0])
        for arm_side in ("left", "right"):
            _apply_arm(track, arm_side, rest + (reach[arm_side] - rest) * bend[:, None])
    return ActionSample("stretch", {"kind": kind, "side": side}, track)


FAMILIES: dict[str, Callable[[np.random.Generator, Body], ActionSample]] = {
    "squat": squat,
    "sit": sit,
    "wave": wave,
    "raise_arms": raise_arms,
    "clap": clap,
    "punch": punch,
    "kick": kick,
    "bow": bow,
    "stretch": stretch,
}
