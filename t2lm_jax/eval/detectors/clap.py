"""clap: clapping the hands in front of the body or overhead.

The action (`detect_action`): at least two closings of the hands (wrists within CLAP_CLOSED after opening
by CLAP_OPEN), each with both hands coming in from the sides (a punch's fist passing the other hand does not
clap) and meeting only briefly (CLAP_MAX_CONTACT: hands that come together and stay together, on a golf
club's grip or joined overhead in a stretch, are held together, not clapped); the position is overhead when
the wrists are above the head at the claps. Measured between the wrists and against the head in the body
frame, so it holds whatever the legs and pelvis do.

The single-family detector (`detect`) asks for no context beyond the action: claps have always been
judged by the hands alone.
"""

from __future__ import annotations

import numpy as np

from t2lm_jax.eval.detection import Detection, absent, hands_distance, rounded
from t2lm_jax.eval.kinematics import FPS, HEAD, L_WRIST, R_WRIST, SIDES, SIGN, WRIST, Kinematics, find_peaks

FAMILY = "clap"

CLAP_CLOSED = 0.16              # wrists closer than this (m) ...
CLAP_OPEN = 0.06                # ... after opening by at least this much (prominence) ...
CLAP_IN_M = 0.02                # ... each hand coming in sideways by at least this much ...
CLAP_IN_FRAMES = 3              # ... over the last frames before the clap ...
# ... and the hands part again: a stretch of frames with the wrists within CLAP_CLOSED of each other lasts at most
# this many frames (1 s) per closing in it (quick small claps may never open beyond CLAP_CLOSED between two claps:
# seven claps in 50 such frames are 7 frames each). A clap is a brief contact (the corpus's claps keep the hands that close for at most 7 frames,
# 0.35 s, at 2-3 claps a second); a golf address joins the hands on the grip for 1.9-3.6 s (37-72 frames) and a
# tennis player's free hand rides on the racket's throat for 1-1.7 s, and hands joined overhead in a stretch
# stay together for seconds: those hands are held together, not clapped.
CLAP_MAX_CONTACT = 20


def detect_action(kin: Kinematics) -> Detection:
    """The claps alone, whatever the rest of the body does (measurements["claps"]: how many, also when
    fewer than the two a clapping needs)."""
    distance = hands_distance(kin)
    # both hands come in from the sides (a punch's fist passing the other hand does not clap)
    inward = {side: kin.body[:, WRIST[side], 0] * SIGN[side] for side in SIDES}

    def both_move_in(t):
        before = max(t - CLAP_IN_FRAMES, 0)
        return all(inward[side][before] - inward[side][t] >= CLAP_IN_M for side in SIDES)

    def stretch(t):
        """[start, end) of the frames around the closing at t with the wrists within CLAP_CLOSED."""
        start, end = t, t + 1
        while start > 0 and distance[start - 1] <= CLAP_CLOSED:
            start -= 1
        while end < len(distance) and distance[end] <= CLAP_CLOSED:
            end += 1
        return start, end

    meetings = [int(t) for t in find_peaks(-distance, CLAP_OPEN, 3) if distance[t] <= CLAP_CLOSED and both_move_in(t)]
    stretches = {t: stretch(t) for t in meetings}
    per_stretch = {s: sum(1 for u in meetings if stretches[u] == s) for s in stretches.values()}
    closings = [t for t in meetings
                if (stretches[t][1] - stretches[t][0]) / per_stretch[stretches[t]] <= CLAP_MAX_CONTACT]
    m = {"claps": len(closings), "min_hands_distance_m": rounded(distance.min(), 3),
         "hands_held_together": len(meetings) - len(closings)}
    if len(closings) < 2:
        held = m["hands_held_together"]
        return absent(FAMILY, f"{len(closings)} clap(s): wrists come within {CLAP_CLOSED} m after opening "
                      f"{CLAP_OPEN} m (closest {m['min_hands_distance_m']} m)"
                      + (f"; {held} time(s) the hands met and stayed together over {CLAP_MAX_CONTACT / FPS:g} s "
                         f"(held, not clapped)" if held else ""), m)
    head = kin.body[:, HEAD, 1]
    wrists = 0.5 * (kin.body[:, L_WRIST, 1] + kin.body[:, R_WRIST, 1])
    above = float(np.median([wrists[t] - head[t] for t in closings]))
    m["wrists_above_head_m"] = rounded(above, 3)
    position = "overhead" if above > 0.0 else "front"
    return Detection(FAMILY, True, {"count": len(closings), "position": position}, m,
                     f"{len(closings)} claps, hands {abs(m['wrists_above_head_m'])} m "
                     f"{'above' if above > 0 else 'below'} the head ({position})")


def detect(kin: Kinematics) -> Detection:
    """The single-family detector: the action; claps need no context (see the module docstring)."""
    return detect_action(kin)
