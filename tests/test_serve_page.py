"""The studio page (GET /) and live mode of `t2lm serve` (t2lm_jax.serve.page, t2lm_jax.serve.live_routes).

Properties:
  * the live routes: a session opens, takes sentences (their number and first frame), refuses a bad one in one
    line naming the field, streams server-sent "start", "sentence" and "frames" events (joints as integer
    millimetres) and ends with its stream; the number of sessions is capped (429) and an idle one ends;
  * over a real server, a stream's client that leaves ends its session and its generator loop (no frames made
    after it left);
  * the page is self-contained (no other origin) and, in headless Chromium: two sentences typed and generated
    with Enter play in the viewer (the canvas draws and changes); "regenerate sentence 2" changes only the
    frames sentence 2's codes reach (sentence 1's first frames are equal in joints.npy before and after); undo
    goes back to the motion before; the BVH link downloads GET motion.bvh's bytes; live mode plays arriving
    frames and captions a submitted sentence; no console error and no request to another origin.
"""

from __future__ import annotations

import io
import json
import time

import numpy as np
import pytest

pytest.importorskip("fastapi")
httpx = pytest.importorskip("httpx")
uvicorn = pytest.importorskip("uvicorn")

from fastapi.testclient import TestClient  # noqa: E402

from t2lm_jax.generate import Generator  # noqa: E402
from t2lm_jax.serve import serving_in_thread  # noqa: E402
from t2lm_jax.serve.app import create_app  # noqa: E402

from browsers import browser_test, launch, playwright_api  # noqa: E402

WALK, WAVE = "a person walks forward", "a person waves with the right hand"
JUMP = "a person jumps in place"


@pytest.fixture(scope="module")
def generator():
    return Generator.load()


@pytest.fixture(scope="module")
def client(generator):
    return TestClient(create_app(generator, max_motions=16, max_frames=600))


def events_of(lines) -> list[tuple[str, dict]]:
    """(event, data) of the server-sent events in `lines`."""
    found, event = [], None
    for line in lines:
        if line.startswith("event: "):
            event = line[len("event: "):]
        elif line.startswith("data: "):
            found.append((event, json.loads(line[len("data: "):])))
    return found


def refused(answer, statuses, field: str) -> str:
    assert answer.status_code in statuses, (answer.status_code, answer.text)
    body = answer.json()
    assert set(body) == {"error"} and "\n" not in body["error"] and field in body["error"], body
    return body["error"]


# -- the live routes ----------------------------------------------------------------------------------------


def test_live_session_says_streams_and_ends(client):
    opened = client.post("/api/live", json={"seed": 1})
    assert opened.status_code == 200, opened.text
    session = opened.json()["session"]
    said = client.post(f"/api/live/{session}/say", json={"text": JUMP, "frames": 40})
    assert said.status_code == 200, said.text
    assert said.json() == {"number": 0, "starts_at_frame": 0}
    refused(client.post(f"/api/live/{session}/say", json={"text": JUMP, "frames": 3}), (400,), "frames")
    refused(client.post(f"/api/live/{session}/say", json={"text": "   ", "frames": 40}), (400,), "text")
    refused(client.post(f"/api/live/{session}/say", json={"text": JUMP}), (400, 422), "frames")
    refused(client.post(f"/api/live/{session}/say", json={"text": 5, "frames": 40}), (400, 422), "text")
    refused(client.post(f"/api/live/{session}/say", json={"text": JUMP, "frames": 40, "x": 1}), (400, 422), "x")
    refused(client.post(f"/api/live/{session}/stream?frames=0"), (405,), "stream")
    refused(client.get(f"/api/live/{session}/stream?frames=0"), (400,), "frames")
    with client.stream("GET", f"/api/live/{session}/stream?frames=60") as stream:
        assert stream.status_code == 200 and stream.headers["content-type"].startswith("text/event-stream")
        events = events_of(stream.iter_lines())
    kinds = [kind for kind, _ in events]
    assert kinds[0] == "start" and kinds.count("frames") == 3 and "sentence" in kinds, kinds
    start = events[0][1]
    assert start["session"] == session and start["fps"] == 20 and start["joints_per_frame"] == 22
    frames = [data for kind, data in events if kind == "frames"]
    assert [chunk["start"] for chunk in frames] == [0, 20, 40] and all(chunk["count"] == 20 for chunk in frames)
    for chunk in frames:
        positions = np.asarray(chunk["positions"])
        assert positions.dtype.kind == "i" and positions.shape == (20 * 22 * 3,)
        assert 500 < positions.reshape(20, 22, 3)[:, 0, 1].mean() < 1500  # the root about 1 m up, in mm
    sentences = [data for kind, data in events if kind == "sentence"]
    assert sentences[0] == {"number": 0, "text": JUMP, "start": 0, "frames": 40, "idle": False,
                            "colour": sentences[0]["colour"]}
    assert frames[0]["sentence"] == [0] * 20 and frames[2]["sentence"][0] == 1  # then the idle sentence
    assert sentences[1]["idle"] and sentences[1]["start"] == 40
    # The stream ended: so did the session.
    refused(client.post(f"/api/live/{session}/say", json={"text": JUMP, "frames": 40}), (404,), "live session")
    refused(client.get(f"/api/live/{session}/stream"), (404,), "live session")


def test_live_sessions_are_capped_and_idle_ones_end(client):
    registry = client.app.state.live
    registry.max_sessions, registry.idle_seconds = 2, 60.0
    try:
        first, second = (client.post("/api/live").json()["session"] for _ in range(2))
        message = refused(client.post("/api/live", json={}), (429,), "live sessions")
        assert "cap" in message
        assert client.delete(f"/api/live/{first}").json() == {"ended": first}
        third = client.post("/api/live", json={"seed": 2})
        assert third.status_code == 200, third.text
        registry.idle_seconds = 0.0  # nothing streams: both are idle now
        time.sleep(0.01)
        refused(client.post(f"/api/live/{second}/say", json={"text": JUMP, "frames": 40}), (404,), "live session")
        assert registry.count() == 0
        refused(client.post("/api/live", json={"seed": -1}), (400, 422), "seed")
    finally:
        registry.max_sessions, registry.idle_seconds = 8, 60.0


def test_page_and_view_routes(client):
    page = client.get("/")
    assert page.status_code == 200 and page.headers["content-type"].startswith("text/html")
    text = page.text
    assert "http://" not in text and "https://" not in text and " src=" not in text
    assert text.count("</script>") == 2 and "T2LMViewer" in text and "innerHTML" not in text
    from t2lm_jax.render.viewer import VIEWER_SCRIPT

    assert VIEWER_SCRIPT.strip() in text  # the viewer's code, the one motion.html runs
    refused(client.get("/api/view/" + "x" * 22), (404,), "no such motion")
    made = client.post("/api/generate", json={"sentences": [{"text": "<b>walks</b>", "frames": 40},
                                                            {"text": WAVE, "frames": 40}], "formats": ["bvh"]})
    assert made.status_code == 200, made.text
    refused(client.get(f"/api/view/{made.json()['id']}"), (404,), "joints.npy")
    made = client.post("/api/generate", json={"sentences": [{"text": "<b>walks</b>", "frames": 40}],
                                              "formats": ["npy"]}).json()
    view = client.get(f"/api/view/{made['id']}").json()
    joints = np.load(io.BytesIO(client.get(f"/api/motions/{made['id']}/joints.npy").content))
    np.testing.assert_array_equal(np.asarray(view["positions"]).reshape(joints.shape), np.rint(joints * 1000))
    assert view["segments"][0]["text"] == "<b>walks</b>" and view["frames"] == 40
    # the note is the model's own verdict on the sentence (the bundled model's caption index)
    entry = client.get(f"/api/motions/{made['id']}/segments.json").json()["segments"][0]
    assert entry["known"] is False and view["segments"][0]["note"].startswith("outside what this model learned")
    flag_sentence(client.app, made["id"], 0)
    assert client.get(f"/api/view/{made['id']}").json()["segments"][0]["note"] == NOTE


# -- over a real server -------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def server(generator):
    """(base URL, app) of an app served by uvicorn in a background thread."""
    app = create_app(generator, max_motions=16, max_frames=600)
    with serving_in_thread(app, timeout=30) as base:
        yield base, app


def wait_until(condition, timeout: float, step: float = 0.1) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(step)
    return condition()


def test_a_client_that_leaves_ends_its_session_and_its_loop(server):
    base, app = server
    registry = app.state.live
    session = httpx.post(base + "/api/live", json={}).json()["session"]
    live = registry.get(session).session
    with httpx.stream("GET", f"{base}/api/live/{session}/stream", timeout=60) as stream:
        lines, reading = [], stream.iter_lines()  # kept: closing the iterator closes the connection
        while sum(line.startswith("event: frames") for line in lines) < 2:
            lines.append(next(reading))
        second = httpx.get(f"{base}/api/live/{session}/stream", timeout=10)  # one stream per session
        assert second.status_code == 409 and "already has a stream" in second.json()["error"], second.text
    assert wait_until(lambda: registry.count() == 0, 10), "the session outlived its client"
    produced = live.frames_produced
    time.sleep(1.5)
    assert live.frames_produced == produced  # its loop stopped
    assert produced <= 120  # about the lead ahead of the two chunks read, not a runaway
    assert httpx.post(f"{base}/api/live/{session}/say", json={"text": JUMP, "frames": 40}).status_code == 404


# -- the page in Chromium -----------------------------------------------------------------------------------


CANVAS_DIGEST = """() => { const c = document.getElementById('view');
    const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data; let ink = 0, sum = 0;
    for (let i = 0; i < d.length; i += 4) { if (d[i] < 200 || d[i+1] < 200 || d[i+2] < 200) { ink++; sum += i; } }
    return [ink, sum]; }"""


def joints_of(base: str, motion_id: str) -> np.ndarray:
    return np.load(io.BytesIO(httpx.get(f"{base}/api/motions/{motion_id}/joints.npy").content))


NOTE = "outside what this model learned; nearest: 'a person sits down on the floor' 0.42"


def flag_sentence(app, motion_id: str, index: int) -> None:
    """Marks sentence `index` of a stored motion as outside what the model learned (as a model with a caption
    index records it in segments.json)."""
    store = app.state.server.store
    path = store.root / motion_id / "segments.json"
    summary = json.loads(path.read_text())
    summary["segments"][index].update(understood_as=[{"caption": "a person sits down on the floor",
                                                      "similarity": 0.42, "family": None, "attributes": {}}],
                                      known=False)
    path.write_text(json.dumps(summary, indent=2) + "\n")
    store.add(motion_id)


def texts(page) -> list[str]:
    return page.eval_on_selector_all("#timeline input.text", "(els) => els.map((el) => el.value)")


@browser_test
def test_the_studio_page_in_chromium(server, tmp_path):
    base, app = server
    errors, requests = [], []
    with playwright_api.sync_playwright() as driver:
        browser = launch(driver)
        page = browser.new_page(viewport={"width": 1300, "height": 800}, accept_downloads=True)
        page.on("console", lambda message: errors.append(message.text) if message.type == "error" else None)
        page.on("pageerror", lambda error: errors.append(str(error)))
        page.on("request", lambda request: requests.append(request.url))
        page.goto(base + "/")
        page.fill('input[aria-label="sentence 1 text"]', WALK)
        page.fill('input[aria-label="sentence 1 frames"]', "160")
        page.fill('input[aria-label="sentence 2 text"]', WAVE)
        page.fill('input[aria-label="sentence 2 frames"]', "48")
        page.press('input[aria-label="sentence 2 text"]', "Enter")  # Enter in a sentence generates
        page.wait_for_function("document.body.dataset.motion && document.body.dataset.busy === 'false'",
                               timeout=60_000)
        first_id = page.evaluate("document.body.dataset.motion")
        page.wait_for_timeout(300)
        one = page.evaluate(CANVAS_DIGEST)
        page.wait_for_timeout(500)
        two = page.evaluate(CANVAS_DIGEST)
        captions = page.inner_text("#segments")
        before = joints_of(base, first_id)
        page.click('button[aria-label="regenerate sentence 2"]')
        page.wait_for_function(f"document.body.dataset.motion !== '{first_id}' && "
                               "document.body.dataset.busy === 'false'", timeout=60_000)
        second_id = page.evaluate("document.body.dataset.motion")
        status = page.inner_text("#status")
        after = joints_of(base, second_id)
        with page.expect_download() as download_info:
            page.click("#downloads a:text-is('motion.bvh')")
        downloaded = open(download_info.value.path(), "rb").read()
        flag_sentence(app, first_id, 0)  # sentence 1 of the first motion: now outside what the model learned
        page.click("#undo")
        page.wait_for_function(f"document.body.dataset.motion === '{first_id}' && "
                               "document.body.dataset.busy === 'false'", timeout=20_000)
        rows = texts(page)
        flagged = page.eval_on_selector_all("#timeline li", "(els) => els.map((el) => [el.className, "
                                            "el.querySelector('.note') ? el.querySelector('.note').textContent : null])")
        hatched = page.eval_on_selector_all("#segments .seg.outside", "(els) => els.map((el) => el.title)")
        # Move, delete and insert through the edit route, by keyboard.
        edits = []
        for button, fill in (("move down sentence 1", None), ("delete sentence 1", None),
                             ("insert sentence 2", JUMP)):
            current = page.evaluate("document.body.dataset.motion")
            if fill:
                page.click("#add")
                page.keyboard.type(fill)
            page.focus(f'button[aria-label="{button}"]')
            page.keyboard.press("Enter")
            page.wait_for_function(f"document.body.dataset.motion !== '{current}' && "
                                   "document.body.dataset.busy === 'false'", timeout=30_000)
            edits.append((texts(page), page.inner_text("#status")))
        # Live mode: the arriving frames play; a sentence said is captioned when it plays.
        page.check("#live-toggle")
        page.wait_for_function("Number(document.body.dataset.liveFrames || 0) >= 40", timeout=60_000)
        page.fill("#live-text", JUMP)
        page.fill("#live-frames", "60")
        page.click("#live-say")
        page.wait_for_function(f"document.getElementById('caption').textContent === {json.dumps(JUMP)}",
                               timeout=40_000)
        live_frame = int(page.evaluate("document.body.dataset.frame"))
        live_log = page.inner_text("#live-log")
        page.uncheck("#live-toggle")
        page.wait_for_timeout(200)
        browser.close()
    assert errors == [], errors
    assert [url for url in requests if not url.startswith(base + "/") and not url.startswith("data:")] == []
    assert one[0] > 2000 and one != two, (one, two)  # it draws, and the drawing moves
    assert WALK in captions and WAVE in captions
    # Sentence 2 (code steps from 40) reaches frames from 4 * (40 - 22) = 72 on: those before are kept.
    receptive, per_code = app.state.server.generator.model.decoder.receptive_field, 4
    kept = per_code * (160 // per_code - receptive)
    assert before.shape == after.shape == (208, 22, 3)
    np.testing.assert_array_equal(after[:kept], before[:kept])
    assert not np.array_equal(after[160:], before[160:])
    assert "replace sentence 2" in status
    assert downloaded == httpx.get(f"{base}/api/motions/{second_id}/motion.bvh").content
    assert rows == [WALK, WAVE]
    assert flagged[0] == ["outside ", "? " + NOTE] and flagged[1] == ["", None], flagged
    assert len(hatched) == 1 and hatched[0] == f"{WALK} \u2014 {NOTE}"
    assert [rows for rows, _ in edits] == [[WAVE, WALK], [WALK], [WALK, JUMP]], edits
    assert [status.split(":")[0].split(",")[0] for _, status in edits] == \
        ["move sentence 1 to position 2", "delete sentence 1", "insert sentence 2"], edits
    assert live_frame >= 40 and JUMP in live_log
    assert wait_until(lambda: app.state.live.count() == 0, 10)  # leaving live mode ended the session
