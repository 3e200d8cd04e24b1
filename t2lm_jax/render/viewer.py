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
"""

from __future__ import annotations

import html
import json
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

_PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>__TITLE__</title>
<meta name="viewport" content="width=device-width, initial-scale=1">
<style>
 body { margin: 0; font: 14px system-ui, sans-serif; background: #fafafa; color: #222; }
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
</style></head>
<body>
<div id="top"><span id="caption"></span></div>
<div id="stage"><canvas id="view"></canvas></div>
<div id="controls">
 <button id="play" title="play / pause (space)">pause</button>
 <div id="bar"><div id="segments"></div><input id="scrub" type="range" min="0" value="0" step="1"></div>
 <span id="clock"></span>
 <label><input id="follow" type="checkbox" checked> follow</label>
</div>
<script type="application/json" id="motion">__DATA__</script>
<script>
"use strict";
const M = JSON.parse(document.getElementById("motion").textContent);
const T = M.frames, J = M.joints_per_frame, P = M.positions;  // millimetres, frame-major
const canvas = document.getElementById("view"), ctx = canvas.getContext("2d");
const scrub = document.getElementById("scrub"), playButton = document.getElementById("play");
const captionEl = document.getElementById("caption"), clockEl = document.getElementById("clock");
const followBox = document.getElementById("follow");
scrub.max = String(T - 1);
let frame = 0, playing = true, yaw = -0.9, pitch = 0.35, distance = 4.5, last = null, accum = 0;
const joint = (t, j) => { const k = 3 * (t * J + j); return [P[k] / 1000, P[k + 1] / 1000, P[k + 2] / 1000]; };
const segmentAt = (t) => M.segments.findIndex((s) => t >= s.start && t < s.end);
const barEl = document.getElementById("segments");
M.segments.forEach((s, i) => {
  const div = document.createElement("div");
  div.className = "seg"; div.textContent = s.text; div.title = s.text;
  if (s.note) {  // a sentence outside what the model learned: hatched, a "?" first, the note as tooltip
    const mark = document.createElement("span");
    mark.className = "seg-mark"; mark.textContent = "?";
    div.classList.add("outside"); div.dataset.outside = "true"; div.title = s.text + " \u2014 " + s.note;
    div.insertBefore(mark, div.firstChild);
  }
  div.dataset.segment = String(i);
  div.style.left = (100 * s.start / T) + "%"; div.style.width = (100 * (s.end - s.start) / T) + "%";
  div.style.backgroundColor = s.colour; barEl.appendChild(div);
});
let captionShown = null;
function showCaption(s) {  // the sentence playing (s: its index, -1 for none) and, for a marked one, its note
  if (s === captionShown) return;
  captionShown = s;
  const seg = s >= 0 ? M.segments[s] : null;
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
M.flagged.forEach((b) => {  // boundaries whose transition lies outside the training data
  const mark = document.createElement("div");
  mark.className = "flag"; mark.title = b.text; mark.style.left = (100 * b.frame / T) + "%";
  barEl.appendChild(mark);
});
function centre(t) {
  if (!followBox.checked) return M.centre;
  const r = joint(t, 0); return [r[0], 0.9, r[2]];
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
  const c = centre(frame), g = M.grid;
  for (let x = g.lo[0]; x <= g.hi[0] + 1e-9; x += g.step) line(project([x, 0, g.lo[1]], c, w, h), project([x, 0, g.hi[1]], c, w, h), "#d0d0d0", 1);
  for (let z = g.lo[1]; z <= g.hi[1] + 1e-9; z += g.step) line(project([g.lo[0], 0, z], c, w, h), project([g.hi[0], 0, z], c, w, h), "#d0d0d0", 1);
  for (let t = 1; t < T; t++) {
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
  showCaption(s);
  clockEl.textContent = (frame / M.fps).toFixed(2) + " s (" + (frame + 1) + "/" + T + ")";
  scrub.value = String(frame);
  document.body.dataset.frame = String(frame);
}
function tick(now) {
  if (last !== null && playing) {
    accum += (now - last) / 1000 * M.fps;
    const steps = Math.floor(accum);
    if (steps > 0) { frame = (frame + steps) % T; accum -= steps; }
  }
  last = now; draw(); requestAnimationFrame(tick);
}
function setPlaying(on) { playing = on; playButton.textContent = on ? "pause" : "play"; }
playButton.addEventListener("click", () => setPlaying(!playing));
document.addEventListener("keydown", (e) => { if (e.code === "Space") { e.preventDefault(); setPlaying(!playing); } });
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
requestAnimationFrame(tick);
</script>
</body></html>
"""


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


def viewer_html(joints, fps: float = 20.0, segments: Optional[Sequence[Segment]] = None, *,
                title: str = "t2lm motion", skeleton: Optional[Skeleton] = None,
                boundaries: Sequence[dict] = (), notes: Sequence[Optional[str]] = ()) -> str:
    """The viewer page (see the module doc) of joints [T, J, 3] (metres, Y up) as a string. `boundaries`:
    `motion.quality.boundary_report` entries; those with flags get a red mark on the scrub bar (its tooltip
    names the measures outside the training data). `notes`: one per segment (None or "" for a sentence the
    model knows, a string for one it flagged), or empty for none; a flagged sentence is marked on the bar and
    in the caption."""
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
    data = {
        "fps": fps, "frames": int(joints.shape[0]), "joints_per_frame": int(joints.shape[1]),
        "positions": np.rint(joints * 1000).astype(np.int64).ravel().tolist(),
        "chains": [list(map(int, chain)) for chain in skeleton.kinematic_chains],
        "sides": [chain_side(skeleton, chain) for chain in skeleton.kinematic_chains],
        "head": int(head_joint(skeleton)),
        "segments": [{"text": text, "start": int(start), "end": int(end),
                      "colour": SEGMENT_COLOURS[index % len(SEGMENT_COLOURS)], "note": notes[index]}
                     for index, (text, start, end) in enumerate(segments)],
        "grid": {"lo": lo.tolist(), "hi": hi.tolist(), "step": step},
        "centre": [float((root[:, 0].min() + root[:, 0].max()) / 2), 0.9,
                   float((root[:, 2].min() + root[:, 2].max()) / 2)],
        "left_colour": LEFT_COLOUR, "right_colour": RIGHT_COLOUR, "centre_colour": CENTRE_COLOUR,
        "flagged": [{"frame": int(entry["frame"]),
                     "text": f"transition at {entry['frame'] / fps:.2f} s outside the training data: "
                             + ", ".join(entry["flags"])}
                    for entry in boundaries if entry.get("flags") and 0 <= int(entry["frame"]) < joints.shape[0]],
    }
    # Every "<" (only ever inside a JSON string) as \u003c: no "</script>" and no "<!--" inside the block.
    text = json.dumps(data, separators=(",", ":")).replace("<", "\\u003c")
    return _PAGE.replace("__TITLE__", html.escape(title)).replace("__DATA__", text)


def write_viewer(joints, path: PathLike, fps: float = 20.0, segments: Optional[Sequence[Segment]] = None, *,
                 title: str = "t2lm motion", skeleton: Optional[Skeleton] = None,
                 boundaries: Sequence[dict] = (), notes: Sequence[Optional[str]] = ()) -> Path:
    """Writes the viewer page of joints [T, J, 3] to `path` (.html), atomically; returns the path. `notes`: as
    `viewer_html`'s."""
    path = _check_path(path, ".html")
    page = viewer_html(joints, fps, segments, title=title, skeleton=skeleton, boundaries=boundaries, notes=notes)
    return _atomic_write(path, lambda tmp: Path(tmp).write_text(page, encoding="utf-8"))


__all__ = ["viewer_html", "write_viewer"]
