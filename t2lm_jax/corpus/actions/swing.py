"""swing: a right-handed sports swing — a golf swing, a tennis forehand or a baseball bat swing (the generator
and the phrasings of its captions).

Every swing is right-handed (a left-handed swing is not generated). The body faces +z; the swing goes from the
right side through the front to the left. The feet stay planted flat on the floor at a stance a little wider
than the hips; the pelvis turns over them (the legs are solved analytically for every frame by the gait
planner's `build`, so the feet do not move: the lead knee bends in toward the ball in the backswing and the
trail knee through the finish, where a real golfer would also lift the right heel) and the trunk turns
further about the spine, so the shoulders turn more than the hips (the "X-factor").

* golf: from standing the golfer takes the address (0.8-1.2 s): hips back 6-9 cm, pelvis tipped forward 33-40
  deg, knees bent 12-18 deg, arms hanging nearly straight, both hands together on the grip in front of the
  thighs, the head down on the ball. Backswing (0.8-1.0 s): the hips turn 28-36 deg and the shoulders 80-95
  deg away from the target, the straight left arm across the chest, the hands above the right shoulder; a
  brief pause at the top. Downswing (0.25 s): the hips lead, the hands drop past the right hip and sweep
  through the ball low in front (about their address height, above the knees) with the hips open 22-30 deg;
  the follow-through (0.35-0.5 s) takes the hands up over the left shoulder as the body rises and turns to
  face the target (hips 45-50 deg, shoulders 85-95 deg). The head stays down on the ball until after impact.
  The finish is held (0.4-0.9 s), then the golfer stands up.
* tennis forehand: a ready position (knees soft, the racket hand in front of the waist with the left hand on
  the racket's throat), a unit turn (0.5-0.7 s: shoulders 70-90 deg to the right, the racket arm back behind
  the right hip at waist height, the left arm pointing across at the ball), the forward swing (0.2-0.25 s)
  with the arm extended through contact at waist height in front and to the right, and the follow-through
  (0.3 s) across the body to the left shoulder, elbow bent, the left hand catching the racket.
* baseball: a batting stance (knees bent, both hands together above and behind the rear shoulder, the head
  turned 45-60 deg toward the pitcher on the left), a small load back (0.4-0.7 s), then the swing: the hips
  open first (to 40-50 deg) and the shoulders follow (to 50-70 deg at contact); the hands sweep level at chest
  height through contact in front (0.15-0.2 s) and wrap around to the left shoulder (0.3-0.4 s).

The hands peak at 7.5-14 m/s (the grip of a club or bat moves that fast). `count` 2 goes back to the address /
ready position / stance after the first swing and swings again. Poses are keyed (trunk, legs, head; the hands'
positions solved per key by the batched inverse kinematics `poses.solve_arms`) and joined by monotone cubic
curves (`poses.monotone_curve`: continuous velocity, no overshoot).
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.corpus.body import (
    FPS, HEAD, L_SHOULDER, L_WRIST, R_SHOULDER, ActionSample, Body, PoseTrack, body_frame_joints,
)
from t2lm_jax.corpus.gait import Plan, Stance, Swing, build, scale
from t2lm_jax.corpus.phrasing import Phrasings, choice, count_noun, count_param, count_times, pick
from t2lm_jax.corpus.poses import (
    DEG, MAX_FRAMES, apply_arm, checked_length, monotone_curve, rest_arm, rest_joints, solve_arms,
)

FAMILY = "swing"
SPORTS = ("golf", "tennis", "baseball")
MAX_COUNT = 2
# Lemmas of which every caption of the family contains at least one.
KEYWORDS = frozenset({"swing", "golf", "forehand", "bat", "club", "racket"})
LEXICON = """
swing = VERB,NOUN
swings swing VERB,NOUN
swinging swing VERB
golf = NOUN
club = NOUN
golfer = NOUN
tennis = NOUN
forehand = NOUN,ADJ
forehands forehand NOUN
racket = NOUN
baseball = NOUN
bat = NOUN,VERB
batter = NOUN
hitting hit VERB
ball = NOUN
as = SCONJ,ADP
if = SCONJ
like = ADP
drive = NOUN
play = VERB
plays play VERB
playing play VERB
practice = VERB
practices practice VERB
practicing practice VERB
level = ADV,ADJ
shot = NOUN
"""

# Arm limits of the inverse kinematics (shoulder flex, abduct, outward twist, elbow; radians): the arms
# reach across the chest in these swings.
ARM_LOWER = np.array([-70, -140, -100, 0]) * DEG
ARM_UPPER = np.array([175, 120, 130, 150]) * DEG
# Posture coordinates of a key (radians / metres): pelvis forward tilt, pelvis turn to the left (about its own
# axis, so that a golfer's trunk stays tipped over the ball), spine turn to the left (on top of the pelvis),
# spine forward bend, spine bend to the left, knee bend, hips shifted back, head turn to the left and head nod
# forward (on top of the trunk).
POSTURE = ("tilt", "yaw", "twist", "flex", "side", "knee", "back", "neck_twist", "neck_flex")
STANCE_HALF_WIDTH = {"golf": (0.15, 0.18), "tennis": (0.16, 0.2), "baseball": (0.2, 0.24)}
TWIST_GAIN = 0.85  # share of the pelvis turn the hips take (the rest turns the ankles a little)
IK_ITERATIONS = 20
MAX_REACH = 0.985     # a wrist target at most this many arm lengths from its shoulder
NECK_TURN = 75 * DEG  # the head turns at most this far on the shoulders


def _posture_angles(posture: dict) -> np.ndarray:
    """Angles [22, 3] of the pelvis and spine of a posture (legs and arms at rest), for the arm IK."""
    track = PoseTrack.standing(1)
    track.angles[0, 0] = (posture["tilt"], posture["yaw"], 0.0)
    track.spine_twist(posture["twist"])
    track.spine_flex(posture["flex"])
    track.spine_side(posture["side"])
    return track.angles[0]


def _landmarks(body: Body, angles: np.ndarray) -> dict:
    """Chest (mid-shoulders), head and both shoulders of a posture, pelvis at the origin."""
    track = PoseTrack.standing(1)
    track.angles[0] = angles
    joints = body_frame_joints(track, body)[0]
    return {"chest": 0.5 * (joints[L_SHOULDER] + joints[R_SHOULDER]), "head": joints[HEAD],
            "left": joints[L_SHOULDER], "right": joints[R_SHOULDER]}


def _place(marks: dict, target, turn: float) -> np.ndarray:
    """A target (landmark, offset): the offset from that landmark in the world axes, or for "trunk" from the
    chest in axes turned by `turn` (radians, the shoulders' turn to the left) about the vertical."""
    anchor, offset = target
    offset = np.asarray(offset, np.float64)
    if anchor == "trunk":
        c, s = np.cos(turn), np.sin(turn)
        return marks["chest"] + np.array([c * offset[0] + s * offset[2], offset[1], -s * offset[0] + c * offset[2]])
    return marks[anchor] + offset


def _within_reach(marks: dict, side: str, target: np.ndarray, arm: float) -> np.ndarray:
    """`target` moved toward that side's shoulder until it is at most MAX_REACH arm lengths from it."""
    offset = target - marks[side]
    distance = float(np.linalg.norm(offset))
    return target if distance <= MAX_REACH * arm else marks[side] + offset * (MAX_REACH * arm / distance)


def _u(rng, low, high):
    return rng.uniform(low, high)


def _golf_keys(rng, arm):
    """(name, seconds after the previous key, posture (degrees / metres), left wrist target, right wrist target,
    left guess, right guess (arm poses in degrees)); a target is (landmark, offset) with the offset in metres
    (x left, y up, z forward), or ("grip", offset) from the left wrist; a posture of None holds the previous key."""
    tilt, knee, back = _u(rng, 33, 40), _u(rng, 12, 18), _u(rng, 0.06, 0.09)
    address = dict(tilt=tilt, knee=knee, back=back, flex=_u(rng, 6, 10), side=-_u(rng, 5, 8), neck_flex=_u(rng, 15, 25))
    hands = ("chest", (_u(rng, 0.02, 0.05), -_u(rng, 0.84, 0.88) * arm, _u(rng, 0.14, 0.18)))
    grip = ("grip", (-0.01, -0.045, 0.01))  # the right hand below the left on the grip
    top_yaw, top_twist = -_u(rng, 28, 36), -_u(rng, 50, 58)
    straight, bent = (40, -30, 0, 8), (40, -20, 0, 20)
    return [
        ("address", _u(rng, 0.8, 1.2), address, hands, grip, straight, bent),
        ("waggle", _u(rng, 0.4, 0.8), None, None, None, None, None),
        ("top", _u(rng, 0.8, 1.0), dict(address, tilt=tilt - 3, yaw=top_yaw, twist=top_twist, side=0.0,
                                        neck_twist=-0.8 * (top_yaw + top_twist)),
         ("head", (-_u(rng, 0.28, 0.34), _u(rng, 0.04, 0.12), _u(rng, -0.05, 0.0))), ("grip", (0.05, -0.01, 0.0)),
         (40, -115, 0, 10), (40, 70, 60, 95)),
        ("pause", _u(rng, 0.05, 0.15), None, None, None, None, None),
        ("delivery", 0.15, dict(address, tilt=tilt - 1, yaw=-5, twist=-45, side=-3, neck_twist=40),
         ("chest", (-_u(rng, 0.2, 0.25), -0.55 * arm, 0.12)), ("grip", (0.0, -0.05, 0.02)), (70, -60, 0, 8),
         (40, -30, 30, 60)),
        ("impact", 0.1, dict(address, yaw=_u(rng, 22, 30), twist=-_u(rng, 17, 25), neck_twist=-5),
         ("chest", (_u(rng, 0.05, 0.1), hands[1][1], hands[1][2])), grip, straight, bent),
        ("release", 0.12, dict(address, tilt=tilt - 8, yaw=40, twist=_u(rng, 5, 15), side=0.0, knee=knee - 4,
                               flex=4, neck_twist=-20, neck_flex=12),
         ("chest", (_u(rng, 0.22, 0.28), -0.55 * arm, 0.14)), ("grip", (0.0, -0.05, 0.0)), (50, 10, -30, 40),
         (70, -60, 0, 8)),
        ("finish", _u(rng, 0.25, 0.35), dict(tilt=_u(rng, 10, 15), yaw=_u(rng, 45, 50), twist=_u(rng, 40, 45), knee=10,
                                            back=0.02, flex=-3, neck_twist=-30, neck_flex=0),
         ("head", (_u(rng, 0.2, 0.28), _u(rng, 0.0, 0.08), -_u(rng, 0.0, 0.1))), ("grip", (-0.04, 0.0, 0.02)),
         (90, 40, -20, 100), (50, -110, 0, 40)),
    ]


def _tennis_keys(rng, arm):
    """As `_golf_keys`; the left hand holds the racket's throat in the ready position and catches it at the end."""
    ready = dict(tilt=_u(rng, 4, 8), knee=_u(rng, 15, 22), back=0.03, flex=3, neck_flex=5)
    turn_yaw, turn_twist = -_u(rng, 30, 40), -_u(rng, 40, 50)
    return [
        ("ready", _u(rng, 0.6, 0.9), ready, ("chest", (0.02, -_u(rng, 0.26, 0.3), _u(rng, 0.34, 0.38))),
         ("chest", (-0.1, -_u(rng, 0.3, 0.36), _u(rng, 0.28, 0.34))), (50, 10, -30, 60), (45, 10, -10, 60)),
        ("hold", _u(rng, 0.2, 0.5), None, None, None, None, None),
        ("turn", _u(rng, 0.5, 0.7), dict(ready, yaw=turn_yaw, twist=turn_twist,
                                         neck_twist=-0.7 * (turn_yaw + turn_twist)),
         ("chest", (-_u(rng, 0.22, 0.28), -0.1, _u(rng, 0.32, 0.4))),
         ("right", (_u(rng, 0.0, 0.08), -_u(rng, 0.15, 0.25), -_u(rng, 0.38, 0.44))), (90, -60, 0, 10),
         (-40, 35, 0, 30)),
        ("contact", _u(rng, 0.2, 0.25), dict(ready, yaw=_u(rng, 5, 15), twist=_u(rng, 5, 15), neck_twist=-10),
         ("chest", (0.18, -0.3, 0.15)), ("chest", (-_u(rng, 0.38, 0.45), -_u(rng, 0.3, 0.38), _u(rng, 0.35, 0.42))),
         (30, 20, 0, 70), (50, 40, 0, 15)),
        ("follow", _u(rng, 0.25, 0.35), dict(ready, yaw=_u(rng, 35, 40), twist=_u(rng, 35, 45), neck_twist=-30),
         ("chest", (0.28, -0.08, 0.15)), ("chest", (_u(rng, 0.2, 0.28), _u(rng, 0.0, 0.08), _u(rng, 0.05, 0.15))),
         (40, 20, 0, 100), (100, -60, 0, 100)),
    ]


def _baseball_keys(rng, arm):
    """As `_golf_keys`; "trunk" offsets turn with the shoulders (x to the trunk's left, z to its front)."""
    stance = dict(tilt=_u(rng, 5, 10), knee=_u(rng, 15, 25), back=0.03, flex=3, neck_twist=_u(rng, 45, 60))
    grip = ("grip", (-0.01, 0.06, -0.01))  # the right hand above the left on the bat
    load_yaw, load_twist = -_u(rng, 10, 15), -_u(rng, 10, 15)
    contact_yaw, contact_twist = _u(rng, 40, 50), _u(rng, 10, 20)
    return [
        ("stance", _u(rng, 0.8, 1.1), stance,
         ("right", (-_u(rng, 0.0, 0.05), _u(rng, 0.12, 0.18), -_u(rng, 0.08, 0.12))), grip, (60, -60, 0, 100),
         (40, 60, 40, 110)),
        ("load", _u(rng, 0.4, 0.7), dict(stance, yaw=load_yaw, twist=load_twist,
                                         neck_twist=stance["neck_twist"] - load_yaw - load_twist),
         ("right", (-0.05, 0.16, -0.16)), grip, (60, -70, 0, 90), (30, 60, 40, 110)),
        ("pause", _u(rng, 0.05, 0.2), None, None, None, None, None),
        ("contact", _u(rng, 0.15, 0.2), dict(stance, yaw=contact_yaw, twist=contact_twist,
                                            neck_twist=max(stance["neck_twist"] - contact_yaw - contact_twist, 0)),
         ("trunk", (-_u(rng, 0.0, 0.06), -_u(rng, 0.12, 0.2), 0.8 * arm)), ("grip", (-0.06, 0.0, -0.01)),
         (85, -40, 0, 10), (80, -60, 0, 40)),
        ("extension", 0.1, dict(stance, yaw=50, twist=35, neck_twist=-15),
         ("trunk", (0.1, -0.12, 0.75 * arm)), ("grip", (-0.05, 0.02, 0.0)), (80, 0, 0, 10), (80, -60, 0, 30)),
        ("finish", _u(rng, 0.2, 0.3), dict(stance, yaw=50, twist=_u(rng, 50, 60), neck_twist=-30),
         ("trunk", (_u(rng, 0.2, 0.25), _u(rng, 0.18, 0.24), _u(rng, 0.16, 0.22))), ("grip", (0.0, 0.05, 0.0)),
         (80, 60, 0, 110), (50, -110, 0, 60)),
    ]


KEYS = {"golf": _golf_keys, "tennis": _tennis_keys, "baseball": _baseball_keys}
# The last key of each sport's set-up: the swing is the keys after it (a second swing returns to it first).
SETUP = {"golf": "waggle", "tennis": "hold", "baseball": "load"}
# Keys of the fast part of a swing, whose durations are never shortened to fit the clip.
FAST = frozenset({"pause", "delivery", "impact", "release", "finish", "contact", "follow", "extension"})


def _solve_keys(body: Body, spec: list, arm: float) -> dict:
    """name -> (posture dict in radians / metres, left arm pose, right arm pose) of every key of a sport."""
    solved, tasks, postures = {}, [], []
    previous = None
    for name, _, posture, left, right, left_guess, right_guess in spec:
        if posture is None:  # a hold of the previous key
            solved[name] = previous
            continue
        values = {k: 0.0 for k in POSTURE}
        values.update(posture)
        values = {k: (v if k == "back" else v * DEG) for k, v in values.items()}
        angles = _posture_angles(values)
        marks = _landmarks(body, angles)
        turn = values["yaw"] + values["twist"]
        left_target = _within_reach(marks, "left", _place(marks, left, turn), arm)
        right_target = _within_reach(marks, "right", left_target + np.asarray(right[1]) if right[0] == "grip"
                                     else _place(marks, right, turn), arm)
        tasks += [("left", left_target, np.asarray(left_guess) * DEG, angles),
                  ("right", right_target, np.asarray(right_guess) * DEG, angles)]
        postures.append((name, values))
        previous = name
        solved[name] = name
    arms = solve_arms(body, tasks, ARM_LOWER, ARM_UPPER, IK_ITERATIONS)
    table = {name: (values, arms[2 * i], arms[2 * i + 1]) for i, (name, values) in enumerate(postures)}
    return {name: table[source] for name, source in solved.items()}


def generate(rng: np.random.Generator, body: Body) -> ActionSample:
    """A right-handed golf swing, tennis forehand or baseball bat swing with the feet planted.

    params: sport {"golf","tennis","baseball"}, count int 1..2 (swings).
    Extra: _contact (frames where each swing meets the ball).
    """
    sport = str(rng.choice(SPORTS))
    count = int(rng.integers(1, MAX_COUNT + 1))
    standing = rest_joints(body)
    arm = float(np.linalg.norm(standing[L_SHOULDER] - standing[L_WRIST]))
    spec = KEYS[sport](rng, arm)
    poses = _solve_keys(body, spec, arm)
    setup = [k[0] for k in spec].index(SETUP[sport])
    durations = {k[0]: k[1] for k in spec}
    # The order of keys: stand, set-up, swing (then back to the set-up and swing again), hold, stand.
    order = [("stand", _u(rng, 0.3, 0.6))] + [(k[0], durations[k[0]]) for k in spec[: setup + 1]]
    for i in range(count):
        if i > 0:
            order += [(spec[setup - 1][0] if setup > 0 else spec[0][0], _u(rng, 0.8, 1.1)),
                      (SETUP[sport], _u(rng, 0.3, 0.5))]
        order += [(k[0], durations[k[0]]) for k in spec[setup + 1:]]
        order += [(spec[-1][0], _u(rng, 0.4, 0.9))]  # the finish held
    order += [("stand", _u(rng, 0.9, 1.3)), ("stand", _u(rng, 0.3, 0.6))]
    # Frames from one key to the next; the slow parts shrink when the clip would be too long.
    steps = np.array([seconds for _, seconds in order]) * FPS
    fast = np.array([name in FAST for name, _ in order])
    limit = MAX_FRAMES - 4
    if steps.sum() > limit:
        steps = np.where(fast, steps, steps * (limit - steps[fast].sum()) / steps[~fast].sum())
    times = np.cumsum(steps)
    num_frames = checked_length(int(np.ceil(times[-1])) + 1)

    rest = {"left": rest_arm(rng), "right": rest_arm(rng)}
    upright = {k: 0.0 for k in POSTURE}
    posture_keys, left_keys, right_keys = [], [], []
    for name, _ in order:
        values, left, right = (upright, rest["left"], rest["right"]) if name == "stand" else poses[name]
        posture_keys.append([values[k] for k in POSTURE])
        left_keys.append(left)
        right_keys.append(right)
    t = np.arange(num_frames, dtype=np.float64)
    times = np.concatenate([[0.0], times])  # standing from the first frame
    posture = monotone_curve(times, [posture_keys[0]] + posture_keys)(t)
    value = {k: posture[:, i] for i, k in enumerate(POSTURE)}

    # Legs: both feet flat where they stand, the pelvis tipped, turned and shifted over them.
    half_width = _u(rng, *STANCE_HALF_WIDTH[sport]) * scale(body)
    toe_out = _u(rng, 0.08, 0.2)
    knee = value["knee"]
    stances = {side: [Stance(0, num_frames - 1, sign * half_width, -0.03 * scale(body), sign * toe_out,
                             knee=lambda f, knee=knee: np.interp(f, t, knee))]
               for side, sign in (("left", 1.0), ("right", -1.0))}
    root = np.stack([np.zeros(num_frames), -value["back"]], -1)
    plan = Plan(root_xz=root, heading=np.zeros(num_frames), stances=stances,
                pelvis_angles=np.stack([value["tilt"], value["yaw"], np.zeros(num_frames)], -1),
                swing={s: Swing() for s in ("left", "right")},
                twist_gain=TWIST_GAIN)
    track, _ = build(plan, body)
    track.spine_twist(value["twist"])
    track.spine_flex(value["flex"])
    track.spine_side(value["side"])
    track.neck_twist(np.clip(value["neck_twist"], -NECK_TURN, NECK_TURN))
    track.neck_flex(value["neck_flex"])
    apply_arm(track, "left", monotone_curve(times, [left_keys[0]] + left_keys)(t))
    apply_arm(track, "right", monotone_curve(times, [right_keys[0]] + right_keys)(t))
    contact_name = {"golf": "impact", "tennis": "contact", "baseball": "contact"}[sport]
    contact = [int(round(time)) for (name, _), time in zip(order, times[1:]) if name == contact_name]
    return ActionSample(FAMILY, {"sport": sport, "count": count, "_contact": contact}, track)


# --- captions --------------------------------------------------------------------------------------

SPORT_SENTENCES = {
    "golf": ["swings a golf club {times}", "takes {swings_golf}", "makes {swings_golf}", "swings a club {times} as if "
             "hitting a golf ball", "hits a golf ball {times} with a club", "practices {poss} golf swing {times}",
             "takes {swings_full} with a golf club", "swings a golf club {times}, like a golfer",
             "plays a golf shot {times}", "bends over a golf ball and swings the club {times}"],
    "tennis": ["hits a tennis forehand {times}", "hits {forehands}", "plays {forehands} with a tennis racket",
               "swings a tennis racket {times} for a forehand", "takes {forehand_swings}",
               "swings a racket across {poss} body {times}, hitting a forehand", "practices a tennis forehand {times}",
               "hits a forehand {times} with a tennis racket", "turns sideways and hits a forehand {times}"],
    "baseball": ["swings a baseball bat {times}", "swings a bat {times} as if hitting a ball",
                 "takes {swings_bat} with a baseball bat", "swings a bat {times}, like a batter",
                 "hits a ball with a baseball bat {times}", "practices {poss} baseball swing {times}",
                 "swings a baseball bat level {times}", "takes {swings_baseball}",
                 "stands like a batter and swings the bat {times}"],
}
SPORT_PHRASES = {
    "golf": ["{swings_golf}", "swinging a golf club {times}", "{swings_full} with a golf club",
             "swinging a club {times} as if hitting a golf ball"],
    "tennis": ["{forehands}", "hitting a tennis forehand {times}", "{forehand_swings} with a racket"],
    "baseball": ["{swings_baseball}", "swinging a baseball bat {times}", "swinging a bat {times} as if hitting a ball"],
}
SPORT_GERUNDS = {
    "golf": ["swinging a golf club {times}", "taking {swings_golf}"],
    "tennis": ["hitting a tennis forehand {times}", "swinging a tennis racket {times}"],
    "baseball": ["swinging a baseball bat {times}", "swinging a bat {times} as if hitting a ball"],
}


def _fill(template: str, count: int, r: np.random.Generator) -> str:
    """A template with its count words: {times} ("twice"; nothing now and then for one swing), and nouns
    ("two golf swings", "a forehand")."""
    times = pick(r, ["", "once"]) if count == 1 else count_times(count, r)
    nouns = {"swings_golf": ("golf swing", "golf swings"), "swings_full": ("full swing", "full swings"),
             "forehands": ("forehand", "forehands"), "forehand_swings": ("forehand swing", "forehand swings"),
             "swings_bat": ("swing", "swings"), "swings_baseball": ("baseball swing", "baseball swings")}
    words = {key: count_noun(count, one, many, "", r) for key, (one, many) in nouns.items()
             if "{" + key + "}" in template}
    return template.format(times=times, poss="{poss}", **words)


def phrasings(p: dict, r: np.random.Generator) -> Phrasings:
    sport = choice(p, "sport", SPORTS)
    count = count_param(p, "count", 1, MAX_COUNT)
    return Phrasings([_fill(t, count, r) for t in SPORT_SENTENCES[sport]],
                     [_fill(t, count, r) for t in SPORT_PHRASES[sport]])


def gerunds(p: dict, r: np.random.Generator) -> list[str]:
    """Participle phrases: "swinging a golf club twice", "hitting a tennis forehand"."""
    sport = choice(p, "sport", SPORTS)
    count = count_param(p, "count", 1, MAX_COUNT)
    return [_fill(t, count, r) for t in SPORT_GERUNDS[sport]]
