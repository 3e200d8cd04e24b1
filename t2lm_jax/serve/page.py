"""The studio page of `t2lm serve` (GET /): a timeline of sentences, the sampling settings, the 3-D viewer and
live mode, in one self-contained page (its style and script inline; it talks only to the server's API).

    GET /                    the page
    GET /api/view/{id}       what the viewer plays for a motion of the store (`viewer.viewer_data`: the joints
                             of its joints.npy in millimetres, its sentences with their notes, its flagged
                             boundaries)

The page. The timeline lists the sentences (text and length in frames, with the length in seconds); a row can
be added, deleted, moved up or down and edited; Enter in a sentence's field or the Generate button sends the
timeline with the seed and sampling settings to POST /api/generate, and the viewer (the one of motion.html:
`viewer.VIEWER_SCRIPT`) plays the result with its captioned scrub bar, boundary marks and notes (a sentence
outside what the model learned is hatched, its note under its row). Once a motion is shown, the timeline's
buttons edit it through POST /api/motions/{id}/edit, each edit a new motion: "Regenerate" resamples one
sentence (with its row's text and length when they were changed), "Insert" adds a new row at its place, and
delete / move act on the motion; "Undo last edit" goes back to the motion before (the ids are kept in the
page). The motion's files are linked for download. The Live switch opens a live session (POST /api/live),
plays its stream (GET /api/live/{id}/stream) in the same viewer and sends the sentences typed (POST
/api/live/{id}/say); switching it off leaves the stream, which ends the session.

Every text a user typed reaches the page's DOM as text (textContent, value), never as markup.
"""

from __future__ import annotations

from pathlib import Path

from fastapi import FastAPI, HTTPException
from fastapi.responses import HTMLResponse

from t2lm_jax.errors import T2LMError

DOWNLOADS = ("joints.npy", "features.npy", "segments.json", "motion.bvh", "motion.gif", "motion.mp4")

STUDIO_STYLE = """
 body { margin: 0; font: 14px system-ui, sans-serif; background: #fafafa; color: #222; }
 header { display: flex; align-items: center; gap: 16px; padding: 6px 12px; background: #eee; }
 header h1 { font-size: 16px; margin: 0; }
 main { display: flex; align-items: flex-start; }
 #panel { width: 470px; flex: none; padding: 8px 12px; box-sizing: border-box; }
 #viewer { flex: 1; min-width: 0; }
 #timeline { padding-left: 1.6em; margin: 4px 0; }
 #timeline li { margin-bottom: 6px; }
 #timeline li.outside { background: repeating-linear-gradient(135deg, #eee 0 2px, transparent 2px 6px); }
 #timeline .row { display: flex; gap: 4px; align-items: center; flex-wrap: wrap; }
 #timeline input.text { width: 16em; }
 #timeline input.frames { width: 4.5em; }
 #timeline .note { font-style: italic; color: #555; font-size: 12px; }
 #timeline li.draft input.text { border-style: dashed; }
 fieldset { margin: 8px 0; } fieldset label { display: inline-block; margin: 2px 8px 2px 0; }
 fieldset input[type=number] { width: 5em; }
 #status.error { color: #b00; }
 #downloads { display: flex; flex-wrap: wrap; gap: 4px 10px; }
 #quality li { color: #b00; }
 .swatch { display: inline-block; width: 10px; height: 10px; border-radius: 2px; }
"""

_PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>t2lm studio</title>
<meta name="viewport" content="width=device-width, initial-scale=1">
<link rel="icon" href="data:,">
<style>__STYLE__</style></head>
<body>
<header><h1>t2lm studio</h1>
 <label><input id="live-toggle" type="checkbox"> Live</label>
 <span id="status" role="status" aria-live="polite"></span></header>
<main>
<section id="panel" aria-label="sentences and settings">
 <div id="studio">
  <h2>Sentences</h2>
  <ol id="timeline"></ol>
  <button id="add" type="button">Add sentence</button>
  <fieldset><legend>Sampling</legend>
   <label>seed <input id="seed" type="number" min="0" step="1" value="0"></label>
   <label>temperature <input id="temperature" type="number" min="0.01" step="0.05" value="1"></label>
   <label>top_k <input id="top_k" type="number" min="0" step="1" value="0"></label>
   <label>top_p <input id="top_p" type="number" min="0.01" max="1" step="0.05" value="1"></label>
   <label><input id="greedy" type="checkbox"> greedy</label>
  </fieldset>
  <button id="generate" type="button">Generate</button>
  <button id="undo" type="button" disabled>Undo last edit</button>
  <h2>Motion</h2>
  <p id="motion-info">none yet</p>
  <ul id="quality" aria-label="transitions outside the training data"></ul>
  <div id="downloads" aria-label="downloads"></div>
 </div>
 <div id="live" hidden>
  <h2>Live</h2>
  <div class="row"><label>sentence <input id="live-text" type="text" value="a person waves with the right hand"></label>
   <label>frames <input id="live-frames" type="number" min="1" step="4" value="60"></label>
   <button id="live-say" type="button">Say</button></div>
  <ol id="live-log" aria-label="sentences performed"></ol>
 </div>
</section>
<section id="viewer" aria-label="viewer">
__MARKUP__
</section>
</main>
<script type="application/json" id="config">__CONFIG__</script>
<script>
__VIEWER__
__STUDIO__
</script>
</body></html>
"""

STUDIO_SCRIPT = r"""
(function () {
  "use strict";
  const C = JSON.parse(document.getElementById("config").textContent);
  const byId = (id) => document.getElementById(id);
  const viewer = T2LMViewer();
  viewer.setPlaying(true);
  const timeline = byId("timeline"), statusEl = byId("status"), undoButton = byId("undo");
  let rows = C.example.map((s) => ({ text: s.text, frames: s.frames, index: null, note: null }));
  let current = null, history = [], busy = false, focusAfter = null;
  const el = (tag, props, ...children) => {
    const node = document.createElement(tag);
    Object.assign(node, props || {});
    node.append(...children);
    return node;
  };
  function say(message, error) {
    statusEl.textContent = message; statusEl.classList.toggle("error", !!error);
    statusEl.setAttribute("role", error ? "alert" : "status");
  }
  async function call(method, url, body) {  // the API's answer, or an Error with its one-line message
    const init = { method, headers: {} };
    if (body !== undefined) { init.body = JSON.stringify(body); init.headers["Content-Type"] = "application/json"; }
    const response = await fetch(url, init);
    const data = await response.json().catch(() => ({ error: "not a JSON answer (" + response.status + ")" }));
    if (!response.ok) throw new Error(data.error || ("HTTP " + response.status));
    return data;
  }
  function setBusy(on) {
    busy = on;
    document.querySelectorAll("#studio button").forEach((b) => { b.disabled = on || (b === undoButton && !history.length); });
    document.body.dataset.busy = on ? "true" : "false";
  }
  async function work(label, job) {  // one request at a time; its outcome in the status line
    if (busy) return;
    setBusy(true); say(label + "\u2026");
    try { await job(); } catch (error) { say(label + " failed: " + error.message, true); }
    finally { setBusy(false); if (focusAfter) { const f = focusAfter(); focusAfter = null; if (f) f.focus(); } }
  }
  const seconds = (frames) => (frames / C.fps).toFixed(2) + " s";
  function render() {
    timeline.replaceChildren();
    rows.forEach((row, i) => {
      const n = i + 1, draft = current && row.index === null;
      const text = el("input", { type: "text", className: "text", value: row.text, maxLength: C.max_text });
      const frames = el("input", { type: "number", className: "frames", value: String(row.frames), min: String(C.min_frames),
                                   max: String(C.max_frames), step: String(C.per_code) });
      const secs = el("span", { className: "secs" }, seconds(row.frames));
      text.setAttribute("aria-label", "sentence " + n + " text"); frames.setAttribute("aria-label", "sentence " + n + " frames");
      text.addEventListener("input", () => { row.text = text.value; });
      frames.addEventListener("input", () => { row.frames = Number(frames.value); secs.textContent = seconds(row.frames); });
      for (const input of [text, frames]) input.addEventListener("keydown", (e) => {
        if (e.key === "Enter") { e.preventDefault(); generate(); }
      });
      const button = (label, aria, action) => {
        const b = el("button", { type: "button", textContent: label });
        b.setAttribute("aria-label", aria + " " + n); b.dataset.action = aria.split(" ")[0];
        b.addEventListener("click", () => action(i)); return b;
      };
      const line = el("div", { className: "row" }, el("label", {}, text), el("label", {}, frames), secs,
        button("\u2191", "move up sentence", moveUp), button("\u2193", "move down sentence", moveDown),
        button("delete", "delete sentence", remove));
      if (current && row.index !== null) line.append(button("regenerate", "regenerate sentence", regenerate));
      if (draft) line.append(button("insert", "insert sentence", insert));
      const item = el("li", { className: (row.note ? "outside " : "") + (draft ? "draft" : "") }, line);
      item.dataset.sentence = String(n);
      if (row.note) item.append(el("div", { className: "note" }, "? " + row.note));
      timeline.append(item);
    });
    setBusy(busy);
  }
  const inMotion = (i) => current && rows[i] && rows[i].index !== null;
  const focusRow = (i, action) => { refocus(i, action); const f = focusAfter(); focusAfter = null; if (f) f.focus(); };
  const refocus = (i, action) => { focusAfter = () => timeline.querySelector('li[data-sentence="' + (i + 1) + '"] button[data-action="' + action + '"]'); };
  function edit(label, body, i, action) {
    refocus(i, action);
    const inserted = body.insert !== undefined ? rows[i] : null;
    return work(label, async () => {
      const answer = await call("POST", "/api/motions/" + current.id + "/edit", body);
      history.push(current); await show(answer, rows.filter((r) => r.index === null && r !== inserted));
      say(answer.edit);
    });
  }
  function moveUp(i) {
    if (i === 0) return;
    if (inMotion(i) && inMotion(i - 1)) return edit("moving sentence " + (i + 1), { move: [i + 1, i] }, i - 1, "move");
    [rows[i - 1], rows[i]] = [rows[i], rows[i - 1]]; render(); focusRow(i - 1, "move");
  }
  function moveDown(i) {
    if (i + 1 >= rows.length) return;
    if (inMotion(i) && inMotion(i + 1)) return edit("moving sentence " + (i + 1), { move: [i + 1, i + 2] }, i + 1, "move");
    [rows[i + 1], rows[i]] = [rows[i], rows[i + 1]]; render(); focusRow(i + 1, "move");
  }
  function remove(i) {
    if (inMotion(i)) return edit("deleting sentence " + (i + 1), { delete: i + 1 }, Math.max(0, i - 1), "delete");
    rows.splice(i, 1); render(); focusRow(Math.max(0, i - 1), "delete");
  }
  function regenerate(i) {
    const row = rows[i], seg = current.segments[row.index], body = { replace: row.index + 1 };
    if (row.text !== seg.text) body.text = row.text;
    if (row.frames !== seg.requested_frames) body.frames = row.frames;
    return edit("regenerating sentence " + (i + 1), body, i, "regenerate");
  }
  function insert(i) {
    const position = rows.slice(0, i).filter((r) => r.index !== null).length + 1, row = rows[i];
    return edit("inserting sentence " + (i + 1), { insert: position, text: row.text, frames: row.frames }, i, "regenerate");
  }
  byId("add").addEventListener("click", () => {
    rows.push({ text: "", frames: C.default_frames, index: null, note: null }); render();
    timeline.querySelector("li:last-child input.text").focus();
  });
  function settings() {
    const number = (id) => Number(byId(id).value);
    return { seed: Math.max(0, Math.round(number("seed"))), temperature: number("temperature"),
             top_k: Math.round(number("top_k")), top_p: number("top_p"), greedy: byId("greedy").checked };
  }
  function generate() {
    return work("generating", async () => {
      const body = Object.assign({ sentences: rows.map((r) => ({ text: r.text, frames: r.frames })) }, settings());
      const answer = await call("POST", "/api/generate", body);
      if (current) history.push(current);
      await show(answer, []);
      say("generated " + answer.frames + " frames (" + seconds(answer.frames) + ")");
    });
  }
  byId("generate").addEventListener("click", generate);
  undoButton.addEventListener("click", () => work("undoing", async () => {
    const previous = history.pop();
    await show(previous, rows.filter((r) => r.index === null));
    say("back to motion " + previous.id);
  }));
  async function show(answer, drafts) {  // a motion of the server: into the viewer, the timeline, the links
    const data = await call("GET", "/api/view/" + answer.id);
    current = answer;
    rows = answer.segments.map((s, k) => ({ text: s.text, frames: s.requested_frames, index: k,
                                            note: data.segments[k] ? data.segments[k].note : null }))
      .concat(drafts);
    if (!live) viewer.load(data);
    lastData = data;
    render();
    byId("motion-info").textContent = "motion " + answer.id + ": " + answer.frames + " frames, " + seconds(answer.frames)
      + (answer.edits.length ? ", " + answer.edits.length + " edit(s)" : "");
    document.body.dataset.motion = answer.id;
    const quality = byId("quality"); quality.replaceChildren();
    answer.boundaries.forEach((b) => { if (b.flags && b.flags.length)
      quality.append(el("li", {}, "transition at " + seconds(b.frame) + " outside the training data: " + b.flags.join(", "))); });
    const links = byId("downloads"); links.replaceChildren();
    C.downloads.filter((name) => answer.files.includes(name)).forEach((name) => {
      const a = el("a", { href: "/api/motions/" + answer.id + "/" + name, textContent: name });
      a.setAttribute("download", name); links.append(a);
    });
  }
  // -- live mode
  let live = null, lastData = null;
  const liveLog = byId("live-log");
  async function startLive() {
    const opened = await call("POST", "/api/live", { seed: settings().seed });
    const controller = new AbortController();
    live = { id: opened.session, controller };
    document.body.dataset.live = opened.session;
    say("live: session open");
    const response = await fetch("/api/live/" + opened.session + "/stream", { signal: controller.signal });
    if (!response.ok) throw new Error((await response.json()).error);
    const reader = response.body.getReader(), decoder = new TextDecoder();
    let buffer = "";
    for (;;) {
      const { value, done } = await reader.read();
      if (done) break;
      buffer += decoder.decode(value, { stream: true });
      let cut;
      while ((cut = buffer.indexOf("\n\n")) >= 0) {
        const block = buffer.slice(0, cut); buffer = buffer.slice(cut + 2);
        let event = "message", data = "";
        for (const part of block.split("\n")) {
          if (part.startsWith("event: ")) event = part.slice(7);
          else if (part.startsWith("data: ")) data += part.slice(6);
        }
        liveEvent(event, JSON.parse(data));
      }
    }
  }
  function liveEvent(event, data) {
    if (event === "start") viewer.startLive(data);
    else if (event === "frames") { viewer.appendFrames(data.start, data.positions); document.body.dataset.liveFrames = String(data.start + data.count); }
    else if (event === "sentence") {
      viewer.addSentence(data);
      if (!data.idle) liveLog.append(el("li", {}, data.text + " (from " + seconds(data.start) + ")"));
    } else if (event === "error") say("live: " + data.error, true);
  }
  function stopLive() {
    if (!live) return;
    live.controller.abort(); live = null; delete document.body.dataset.live;
    if (lastData) viewer.load(lastData);
  }
  byId("live-toggle").addEventListener("change", (e) => {
    const on = e.target.checked;
    byId("live").hidden = !on; byId("studio").hidden = on;
    if (on) startLive().catch((error) => { if (error.name !== "AbortError") say("live: " + error.message, true); });
    else { stopLive(); say("live: off"); }
  });
  async function liveSay() {
    if (!live) return;
    const text = byId("live-text").value, frames = Number(byId("live-frames").value);
    try {
      const answer = await call("POST", "/api/live/" + live.id + "/say", { text, frames });
      say("live: sentence " + answer.number + " starts at " + seconds(answer.starts_at_frame));
    } catch (error) { say("live: " + error.message, true); }
  }
  byId("live-say").addEventListener("click", liveSay);
  byId("live-text").addEventListener("keydown", (e) => { if (e.key === "Enter") { e.preventDefault(); liveSay(); } });
  render();
})();
"""


def studio_html(config: dict) -> str:
    """The studio page (module doc) with `config`: fps, the model's length range (min_frames, max_frames,
    per_code), default_frames, max_text, the example timeline (`example`) and the files linked (`downloads`)."""
    import re

    from t2lm_jax.render.viewer import VIEWER_MARKUP, VIEWER_SCRIPT, VIEWER_STYLE, script_json

    parts = {"__STYLE__": VIEWER_STYLE + STUDIO_STYLE, "__MARKUP__": VIEWER_MARKUP, "__CONFIG__": script_json(config),
             "__VIEWER__": VIEWER_SCRIPT.strip("\n"), "__STUDIO__": STUDIO_SCRIPT.strip("\n")}
    return re.sub("|".join(parts), lambda match: parts[match.group(0)], _PAGE)


def page_config(state) -> dict:
    """The page's config for the server's model (`state`: app.py's `ServerState`)."""
    lengths = state.description.get("frames") or {}
    low, high, step = int(lengths.get("min", 4)), int(lengths.get("max", 196)), int(lengths.get("per_code", 4))
    default = min(max(60, low), high)
    return {"fps": int(lengths.get("fps", 20)), "min_frames": low, "max_frames": high, "per_code": step,
            "default_frames": default, "max_text": 500, "downloads": list(DOWNLOADS),
            "example": [{"text": "a person walks forward", "frames": default},
                        {"text": "a person waves with the right hand", "frames": default}]}


def view_data(state, motion_id: str) -> dict:
    """`viewer_data` of motion `motion_id` of the store: its joints.npy, its sentences and their notes, its
    boundaries. 404 for an unknown motion or one without joints.npy."""
    import numpy as np

    from t2lm_jax.models.caption_index import Understanding
    from t2lm_jax.render.viewer import viewer_data

    record = state.known(motion_id)
    path = state.store.file(motion_id, "joints.npy")
    try:
        if path is None:
            raise FileNotFoundError("joints.npy")
        joints = np.load(Path(path), allow_pickle=False)
    except (OSError, ValueError):
        raise HTTPException(404, f"motion {record.id}: no joints.npy to view (generate it with the npy format)") \
            from None
    summary = record.summary
    segments = [(str(s.get("text", "")), int(s["start"]), int(s["end"])) for s in summary["segments"]]
    notes = []
    for index, entry in enumerate(summary["segments"]):
        understanding = Understanding.from_json(entry, f"motion {record.id}: segments[{index}]")
        notes.append(understanding.note() if understanding is not None else None)
    try:
        return viewer_data(joints, float(summary.get("fps", 20)), segments, boundaries=summary["boundaries"],
                           notes=notes)
    except T2LMError as error:
        raise T2LMError(f"motion {record.id}: {error}") from None


def add_page_routes(app: FastAPI, state) -> None:
    """Adds GET / (the studio page) and GET /api/view/{id} to `app` over `state` (app.py's `ServerState`)."""
    page = studio_html(page_config(state))

    @app.get("/", response_class=HTMLResponse, include_in_schema=False)
    def studio() -> HTMLResponse:
        """The studio page."""
        return HTMLResponse(page, headers={"Cache-Control": "no-store", "X-Content-Type-Options": "nosniff"})

    @app.get("/api/view/{motion_id}")
    def view(motion_id: str) -> dict:
        """What the studio's viewer plays for a motion: `t2lm_jax.render.viewer.viewer_data` of its joints."""
        return view_data(state, motion_id)


__all__ = ["add_page_routes", "studio_html", "page_config", "view_data", "DOWNLOADS"]
