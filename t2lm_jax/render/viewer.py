"""A self-contained HTML viewer of a motion: one file, no network, that opens and plays at once.

    from t2lm_jax.render.viewer import write_viewer
    write_viewer(joints, "motion.html", fps=20, segments=[("a person waves", 0, 60), ...])

The page holds the joints (millimetres, as integers in a JSON block), the skeleton's chains and the segments,
and draws on a 2-D canvas with its own perspective camera (no WebGL, no library): a floor grid (0.5 m), the
root's trail on the floor (the part already walked solid), the body (left limbs blue, right red, the spine in
the colour of the sentence playing), and the current sentence above. Controls: space or the button plays and
pauses, the scrub bar (coloured by sentence, each captioned) seeks, dragging orbits, the wheel zooms, and
"follow" keeps the camera on the body. It plays in real time at `fps`, looping.

A sentence given a note (`notes`, e.g. the model's "outside what this model learned; nearest: ..." for a sentence
far from its training captions) is marked: its part of the scrub bar is hatched, starts with a "?" and has the
note in its tooltip (`.seg.outside`, `data-outside="true"`), and while it plays the caption reads
"TEXT — ? NOTE" (`#caption[data-outside="true"]`, the note in `#caption .outside-note`).

The player is one piece of style (`VIEWER_STYLE`), markup (`VIEWER_MARKUP`) and script (`VIEWER_SCRIPT`, the
`T2LMViewer()` factory) over the data of `viewer_data`; motion.html is those with the motion's data block, and
the studio page of `t2lm serve` (`t2lm_jax.serve.page`) embeds the same three, loading motions into the player
and feeding it live frames (`startLive`, `appendFrames`, `addSentence`).
"""

from __future__ import annotations

import html
import json
import re
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from t2lm_jax.errors import T2LMError
from t2lm_jax.motion.skeleton import Skeleton
from t2lm_jax.render.scene import CENTRE_COLOUR, LEFT_COLOUR, RIGHT_COLOUR, SEGMENT_COLOURS, chain_side, head_joint
from t2lm_jax.render.stick import (
    PathLike,
    Segment,
    _atomic_write,
    _check_fps,
    _check_joints,
    _check_path,
    _check_segments,
    _skeleton,
)

# The viewer's style, markup and script: one piece, used by motion.html (`viewer_html`) and by the studio page
# of `t2lm serve` (`t2lm_jax.serve.page`), which load motions into it and feed it live frames.
VIEWER_STYLE = """
 #top { padding: 8px 12px; min-height: 22px; font-weight: 600; }
 #stage { position: relative; }
 canvas#view { display: block; width: 100%; height: 70vh; background: #fff; cursor: grab; }
 #controls { display: flex; align-items: center; gap: 8px; padding: 6px 12px; }
 #bar { position: relative; flex: 1; height: 34px; }
 #bar input { position: absolute; left: 0; top: 18px; width: 100%; margin: 0; }
 .seg { position: absolute; top: 0; height: 16px; overflow: hidden; white-space: nowrap; font-size: 11px;
        color: #fff; padding: 1px 3px; box-sizing: border-box; border-right: 1px solid #fff; }
 .seg.outside { background-image: repeating-linear-gradient(135deg, rgba(255,255,255,0.35) 0 2px,
        transparent 2px 6px); outline: 1px dashed #222; outline-offset: -1px; text-shadow: 0 0 2px #000; }
 .seg .seg-mark { display: inline-block; margin-right: 3px; padding: 0 3px; border-radius: 6px; background: #222;
        color: #fff; font-weight: 700; }
 #caption .outside-mark { display: inline-block; min-width: 1.1em; text-align: center; border-radius: 50%;
        background: #222; color: #fff; font-size: 12px; }
 #caption .outside-note { font-weight: 400; font-style: italic; color: #444; }
 .flag { position: absolute; top: -4px; width: 0; height: 24px; border-left: 3px solid #d00; cursor: help; }
 #clock { font-variant-numeric: tabular-nums; min-width: 9em; text-align: right; }
 button { font: inherit; }
"""

VIEWER_MARKUP = """<div id="top"><span id="caption" aria-live="polite"></span></div>
<div id="stage"><canvas id="view" aria-label="the motion, in 3-D"></canvas></div>
<div id="controls">
 <button id="play" title="play / pause (space)">pause</button>
 <div id="bar"><div id="segments"></div><input id="scrub" type="range" min="0" value="0" step="1"
   aria-label="frame"></div>
 <span id="clock"></span>
 <label><input id="follow" type="checkbox" checked> follow</label>
</div>"""

# T2LMViewer(): the player over the markup above. viewer.load(data) plays a motion (`viewer_data`'s dict),
# looping; viewer.startLive(skeleton) then appendFrames(start, positions) / addSentence(sentence) play frames as
# they arrive (no loop: it waits at the newest frame), keeping the last `liveHistory` frames.
VIEWER_SCRIPT = r"""
function T2LMViewer(options) {
  "use strict";
  options = options || {};
  const byId = (id) => document.getElementById(id);
  const canvas = byId("view"), ctx = canvas.getContext("2d");
  const scrub = byId("scrub"), playButton = byId("play"), barEl = byId("segments");
  const captionEl = byId("caption"), clockEl = byId("clock"), followBox = byId("follow");
  const liveHistory = options.liveHistory || 1200;
  let M = null, J = 0, live = false, frame = 0, playing = true, yaw = -0.9, pitch = 0.35, distance = 4.5;
  let last = null, accum = 0, captionShown = null;
  const first = () => M.first || 0, end = () => first() + M.frames;
  const joint = (t, j) => { const k = 3 * ((t - first()) * J + j), P = M.positions;
    return [P[k] / 1000, P[k + 1] / 1000, P[k + 2] / 1000]; };
  const segmentAt = (t) => M.segments.findIndex((s) => t >= s.start && t < s.end);
  function renderBar() {  // the scrub bar's sentences (coloured, captioned) and boundary marks
    barEl.replaceChildren();
    const lo = first(), span = Math.max(1, M.frames);
    scrub.min = String(lo); scrub.max = String(Math.max(lo, end() - 1));
    M.segments.forEach((s, i) => {
      const a = Math.max(s.start, lo), b = Math.min(s.end, end());
      if (b <= a) return;
      const div = document.createElement("div");
      div.className = "seg"; div.textContent = s.text; div.title = s.text;
      if (s.note) {  // a sentence outside what the model learned: hatched, a "?" first, the note as tooltip
        const mark = document.createElement("span");
        mark.className = "seg-mark"; mark.textContent = "?";
        div.classList.add("outside"); div.dataset.outside = "true"; div.title = s.text + " \u2014 " + s.note;
        div.insertBefore(mark, div.firstChild);
      }
      div.dataset.segment = String(i);
      div.style.left = (100 * (a - lo) / span) + "%"; div.style.width = (100 * (b - a) / span) + "%";
      div.style.backgroundColor = s.colour; barEl.appendChild(div);
    });
    M.flagged.forEach((f) => {  // boundaries whose transition lies outside the training data
      if (f.frame < lo || f.frame >= end()) return;
      const mark = document.createElement("div");
      mark.className = "flag"; mark.title = f.text; mark.style.left = (100 * (f.frame - lo) / span) + "%";
      barEl.appendChild(mark);
    });
  }
  function showCaption(seg) {  // the sentence playing (null for none) and, for a marked one, its note
    if (seg === captionShown) return;
    captionShown = seg;
    captionEl.textContent = seg ? seg.text : ""; captionEl.style.color = seg ? seg.colour : "#222";
    if (seg && seg.note) {
      const mark = document.createElement("span"), note = document.createElement("span");
      mark.className = "outside-mark"; mark.textContent = "?"; mark.title = seg.note;
      note.className = "outside-note"; note.textContent = seg.note;
      captionEl.append(" \u2014 ", mark, " ", note);
      captionEl.dataset.outside = "true";
    } else {
      delete captionEl.dataset.outside;
    }
  }
  function centre(t) {
    if (!followBox.checked && M.centre) return M.centre;
    const r = joint(t, 0); return [r[0], 0.9, r[2]];
  }
  function grid(c) {  // the motion's floor grid, or for live frames one around the body
    if (M.grid) return M.grid;
    const step = 0.5, snap = (v) => Math.round(v / step) * step;
    return { lo: [snap(c[0]) - 2, snap(c[2]) - 2], hi: [snap(c[0]) + 2, snap(c[2]) + 2], step };
  }
  function project(p, c, w, h) {
    const x = p[0] - c[0], y = p[1] - c[1], z = p[2] - c[2];
    const cy = Math.cos(yaw), sy = Math.sin(yaw), cp = Math.cos(pitch), sp = Math.sin(pitch);
    const x1 = cy * x - sy * z, z1 = sy * x + cy * z;
    const y2 = cp * y - sp * z1, z2 = sp * y + cp * z1;
    const depth = distance + z2, f = 0.9 * Math.min(w, h) / depth;
    return [w / 2 + f * x1, h / 2 - f * y2, depth];
  }
  function line(a, b, colour, width) {
    ctx.strokeStyle = colour; ctx.lineWidth = width; ctx.beginPath(); ctx.moveTo(a[0], a[1]); ctx.lineTo(b[0], b[1]); ctx.stroke();
  }
  function draw() {
    const w = canvas.clientWidth, h = canvas.clientHeight, dpr = window.devicePixelRatio || 1;
    if (canvas.width !== Math.round(w * dpr) || canvas.height !== Math.round(h * dpr)) {
      canvas.width = Math.round(w * dpr); canvas.height = Math.round(h * dpr);
    }
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0); ctx.clearRect(0, 0, w, h);
    if (!M || !M.frames) return;
    const c = centre(frame), g = grid(c), T = end();
    for (let x = g.lo[0]; x <= g.hi[0] + 1e-9; x += g.step) line(project([x, 0, g.lo[1]], c, w, h), project([x, 0, g.hi[1]], c, w, h), "#d0d0d0", 1);
    for (let z = g.lo[1]; z <= g.hi[1] + 1e-9; z += g.step) line(project([g.lo[0], 0, z], c, w, h), project([g.hi[0], 0, z], c, w, h), "#d0d0d0", 1);
    for (let t = first() + 1; t < T; t++) {
      const a = joint(t - 1, 0), b = joint(t, 0), s = segmentAt(t);
      line(project([a[0], 0, a[2]], c, w, h), project([b[0], 0, b[2]], c, w, h),
           t <= frame ? (s >= 0 ? M.segments[s].colour : "#555") : "#cccccc", t <= frame ? 2 : 1);
    }
    const s = segmentAt(frame), spine = s >= 0 ? M.segments[s].colour : M.centre_colour;
    const chains = M.chains.map((chain, i) => ({ chain, colour: M.sides[i] === "left" ? M.left_colour : M.sides[i] === "right" ? M.right_colour : spine,
      depth: chain.reduce((acc, j) => acc + project(joint(frame, j), c, w, h)[2], 0) / chain.length }));
    chains.sort((a, b) => b.depth - a.depth);
    ctx.lineCap = "round"; ctx.lineJoin = "round";
    for (const { chain, colour } of chains) {
      ctx.strokeStyle = colour; ctx.lineWidth = 5; ctx.beginPath();
      chain.forEach((j, k) => { const q = project(joint(frame, j), c, w, h); if (k) ctx.lineTo(q[0], q[1]); else ctx.moveTo(q[0], q[1]); });
      ctx.stroke();
    }
    const head = project(joint(frame, M.head), c, w, h);
    ctx.fillStyle = spine; ctx.beginPath(); ctx.arc(head[0], head[1], 8, 0, 2 * Math.PI); ctx.fill();
    showCaption(s >= 0 ? M.segments[s] : null);
    clockEl.textContent = (frame / M.fps).toFixed(2) + " s (" + (frame + 1) + "/" + (live ? "live" : T) + ")";
    scrub.value = String(frame);
    document.body.dataset.frame = String(frame);
  }
  function tick(now) {
    if (M && M.frames && last !== null && playing) {
      accum += (now - last) / 1000 * M.fps;
      const steps = Math.floor(accum);
      if (steps > 0) {
        accum -= steps;
        frame = live ? Math.min(frame + steps, end() - 1) : first() + (frame - first() + steps) % M.frames;
      }
      if (live && end() - 1 - frame > 3 * M.fps) frame = end() - 1 - M.fps;  // far behind: catch up
    }
    last = now; draw(); requestAnimationFrame(tick);
  }
  function setPlaying(on) { playing = on; playButton.textContent = on ? "pause" : "play"; }
  const typing = (el) => el && el !== playButton && (["TEXTAREA", "SELECT", "BUTTON", "A"].includes(el.tagName) ||
    (el.tagName === "INPUT" && !["checkbox", "radio", "range"].includes(el.type)));
  playButton.addEventListener("click", () => setPlaying(!playing));
  document.addEventListener("keydown", (e) => {
    if (e.code === "Space" && !typing(e.target)) { e.preventDefault(); setPlaying(!playing); }
  });
  scrub.addEventListener("input", () => { frame = Number(scrub.value); accum = 0; });
  let drag = null;
  canvas.addEventListener("pointerdown", (e) => { drag = [e.clientX, e.clientY]; canvas.setPointerCapture(e.pointerId); });
  canvas.addEventListener("pointermove", (e) => {
    if (!drag) return;
    yaw += (e.clientX - drag[0]) * 0.01; pitch = Math.max(-0.2, Math.min(1.4, pitch + (e.clientY - drag[1]) * 0.01));
    drag = [e.clientX, e.clientY];
  });
  canvas.addEventListener("pointerup", () => { drag = null; });
  canvas.addEventListener("wheel", (e) => { e.preventDefault(); distance = Math.max(1.2, Math.min(30, distance * Math.exp(e.deltaY * 0.001))); }, { passive: false });
  function load(data) {  // a whole motion (viewer_data), played from its first frame, looping
    M = Object.assign({ first: 0 }, data); J = M.joints_per_frame; live = false;
    frame = 0; accum = 0; captionShown = undefined; renderBar();
  }
  function liveEnds() {  // a live sentence lasts until the next one starts (or the newest frame)
    M.segments.forEach((s, i) => { s.end = i + 1 < M.segments.length ? M.segments[i + 1].start : Math.max(s.start + 1, end()); });
  }
  function startLive(skeleton) {  // an empty live motion of `skeleton` (viewer_data's keys without frames)
    M = Object.assign({}, skeleton, { first: 0, frames: 0, positions: [], segments: [], flagged: [] });
    delete M.grid; delete M.centre;
    J = M.joints_per_frame; live = true; frame = 0; accum = 0; captionShown = undefined; renderBar();
  }
  function appendFrames(start, positions) {  // live frames [start, ...) as millimetres, frame-major
    if (!M.frames) { M.first = start; frame = start; }
    for (let i = 0; i < positions.length; i++) M.positions.push(positions[i]);
    M.frames += positions.length / (3 * J);
    const drop = M.frames - liveHistory;
    if (drop > 0) {
      M.positions.splice(0, 3 * J * drop); M.frames -= drop; M.first += drop;
      while (M.segments.length > 1 && M.segments[1].start <= M.first) M.segments.shift();
      if (frame < M.first) frame = M.first;
    }
    liveEnds(); renderBar();
  }
  function addSentence(s) {  // a live sentence starting at s.start: {text, start, colour, note}
    M.segments.push({ text: s.text, start: s.start, end: s.start + 1, colour: s.colour, note: s.note || null });
    liveEnds(); renderBar();
  }
  requestAnimationFrame(tick);
  return { load, startLive, appendFrames, addSentence, setPlaying,
           get frame() { return frame; }, get live() { return live; }, get data() { return M; } };
}
"""

_PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>__TITLE__</title>
<meta name="viewport" content="width=device-width, initial-scale=1">
<style>
 body { margin: 0; font: 14px system-ui, sans-serif; background: #fafafa; color: #222; }
__STYLE__</style></head>
<body>
__MARKUP__
<script type="application/json" id="motion">__DATA__</script>
<script>
__SCRIPT__
T2LMViewer().load(JSON.parse(document.getElementById("motion").textContent));
</script>
</body></html>
"""


def script_json(data) -> str:
    """`data` as JSON for an HTML script block: every "<" (only ever inside a JSON string) as \\u003c, so no
    "</script>" and no "<!--" inside the block."""
    return json.dumps(data, separators=(",", ":")).replace("<", "\\u003c")


def skeleton_data(skeleton: Skeleton, fps: float = 20.0) -> dict:
    """What the viewer draws a body of `skeleton` with: fps, joints per frame, the kinematic chains, each
    chain's side, the head joint and the colours (`viewer_data` without the frames and sentences)."""
    return {"fps": fps, "joints_per_frame": int(skeleton.num_joints),
            "chains": [list(map(int, chain)) for chain in skeleton.kinematic_chains],
            "sides": [chain_side(skeleton, chain) for chain in skeleton.kinematic_chains],
            "head": int(head_joint(skeleton)),
            "left_colour": LEFT_COLOUR, "right_colour": RIGHT_COLOUR, "centre_colour": CENTRE_COLOUR}


def millimetres(joints: np.ndarray) -> list[int]:
    """Joints [T, J, 3] (metres) as the viewer's positions: millimetres, rounded to integers, frame-major."""
    return np.rint(np.asarray(joints, np.float64) * 1000).astype(np.int64).ravel().tolist()


def _check_notes(notes, num_segments: int) -> list[Optional[str]]:
    """`notes` as one entry per segment (None for a sentence without a note); T2LMError for a count other than
    the segments' or an entry that is not a string or None."""
    if notes is None:
        notes = ()
    if isinstance(notes, (str, bytes)):
        raise T2LMError("notes must be a list of one note (a string or None) per segment, got a string")
    notes = list(notes)
    if not notes:
        return [None] * num_segments
    if len(notes) != num_segments:
        raise T2LMError(f"notes: {len(notes)} notes for {num_segments} segments (one per segment, None for none)")
    for index, note in enumerate(notes):
        if note is not None and not isinstance(note, str):
            raise T2LMError(f"notes[{index}]: a note must be a string or None, got {type(note).__name__}")
    return [note or None for note in notes]


def viewer_data(joints, fps: float = 20.0, segments: Optional[Sequence[Segment]] = None, *,
                skeleton: Optional[Skeleton] = None, boundaries: Sequence[dict] = (),
                notes: Sequence[Optional[str]] = ()) -> dict:
    """What the viewer plays (`T2LMViewer().load(...)`) for joints [T, J, 3] (metres, Y up): the skeleton's
    `skeleton_data`, the frames as `millimetres`, the segments (text, start, end, colour, note), the floor
    grid, the motion's centre and the flagged boundaries. Arguments as `viewer_html`'s; T2LMError for bad
    ones."""
    joints = _check_joints(joints)
    skeleton = _skeleton(joints, skeleton)
    fps = _check_fps(fps)
    segments = _check_segments(segments, joints.shape[0])
    notes = _check_notes(notes, len(segments))
    floor = joints[..., [0, 2]].reshape(-1, 2)
    step = 0.5
    lo = np.floor((floor.min(0) - 1.0) / step) * step
    hi = np.ceil((floor.max(0) + 1.0) / step) * step
    root = joints[:, 0]
    body = skeleton_data(skeleton, fps)
    body["joints_per_frame"] = int(joints.shape[1])
    return {
        **body, "frames": int(joints.shape[0]), "positions": millimetres(joints),
        "segments": [{"text": text, "start": int(start), "end": int(end),
                      "colour": SEGMENT_COLOURS[index % len(SEGMENT_COLOURS)], "note": notes[index]}
                     for index, (text, start, end) in enumerate(segments)],
        "grid": {"lo": lo.tolist(), "hi": hi.tolist(), "step": step},
        "centre": [float((root[:, 0].min() + root[:, 0].max()) / 2), 0.9,
                   float((root[:, 2].min() + root[:, 2].max()) / 2)],
        "flagged": [{"frame": int(entry["frame"]),
                     "text": f"transition at {entry['frame'] / fps:.2f} s outside the training data: "
                             + ", ".join(entry["flags"])}
                    for entry in boundaries if entry.get("flags") and 0 <= int(entry["frame"]) < joints.shape[0]],
    }


def viewer_html(joints, fps: float = 20.0, segments: Optional[Sequence[Segment]] = None, *,
                title: str = "t2lm motion", skeleton: Optional[Skeleton] = None,
                boundaries: Sequence[dict] = (), notes: Sequence[Optional[str]] = ()) -> str:
    """The viewer page (see the module doc) of joints [T, J, 3] (metres, Y up) as a string. `boundaries`:
    `motion.quality.boundary_report` entries; those with flags get a red mark on the scrub bar (its tooltip
    names the measures outside the training data). `notes`: one per segment (None or "" for a sentence the
    model knows, a string for one it flagged), or empty for none; a flagged sentence is marked on the bar and
    in the caption."""
    data = viewer_data(joints, fps, segments, skeleton=skeleton, boundaries=boundaries, notes=notes)
    parts = {"__TITLE__": html.escape(title), "__STYLE__": VIEWER_STYLE.lstrip("\n"), "__MARKUP__": VIEWER_MARKUP,
             "__SCRIPT__": VIEWER_SCRIPT.strip("\n"), "__DATA__": script_json(data)}
    return re.sub("|".join(parts), lambda match: parts[match.group(0)], _PAGE)


def write_viewer(joints, path: PathLike, fps: float = 20.0, segments: Optional[Sequence[Segment]] = None, *,
                 title: str = "t2lm motion", skeleton: Optional[Skeleton] = None,
                 boundaries: Sequence[dict] = (), notes: Sequence[Optional[str]] = ()) -> Path:
    """Writes the viewer page of joints [T, J, 3] to `path` (.html), atomically; returns the path. `notes`: as
    `viewer_html`'s."""
    path = _check_path(path, ".html")
    page = viewer_html(joints, fps, segments, title=title, skeleton=skeleton, boundaries=boundaries, notes=notes)
    return _atomic_write(path, lambda tmp: Path(tmp).write_text(page, encoding="utf-8"))


__all__ = ["viewer_html", "write_viewer", "viewer_data", "skeleton_data", "millimetres", "script_json",
           "VIEWER_STYLE", "VIEWER_MARKUP", "VIEWER_SCRIPT"]
