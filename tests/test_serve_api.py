"""The HTTP API of `t2lm serve` (t2lm_jax.serve) and the serve command.

Properties:
  * every route answers: generate, the motion, its files (media types), edit, health, model, /docs;
  * the server's motions are the CLI's: POST /api/generate writes the files `t2lm generate` writes for the same
    sentences, seed and settings, byte for byte, and an edit the folder `t2lm edit` writes (segments.json's edit
    line records the seconds it took, which are compared without it);
  * concurrent clients each get exactly what the same request alone gives;
  * every bad request is a 4xx {"error": one line naming the field} and none reaches the catch-all 500 handler;
    a fuzz test sends bodies mixing well-formed and broken fields (its app's max_frames=1 refuses every
    well-formed one before the model runs, so each example is cheap);
  * texts are data: markup in a sentence comes back as text and does not break the viewer's script blocks;
  * the store keeps max_motions motions, the oldest removed (its id then answers 404);
  * `t2lm serve` refuses a missing extra, a taken port and bad caps in one line, warns when bound beyond the
    loopback, and a subprocess server stops on SIGINT within seconds, without a traceback.
"""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("fastapi")
httpx = pytest.importorskip("httpx")

from fastapi.testclient import TestClient  # noqa: E402
from hypothesis import event, given  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from t2lm_jax import cli  # noqa: E402
from t2lm_jax.generate import Generator  # noqa: E402
from t2lm_jax.serve.app import create_app  # noqa: E402
from t2lm_jax.serve.store import SERVED_FILES, MotionStore  # noqa: E402
from tests.fuzzing import fuzz_settings  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
WALK, WAVE = "a person walks forward", "a person waves with the right hand"
TWO = [{"text": WALK, "frames": 40}, {"text": WAVE, "frames": 48}]


@pytest.fixture(scope="module")
def generator():
    return Generator.load()


@pytest.fixture(scope="module")
def app(generator):
    return create_app(generator, max_motions=32, max_frames=300, max_sentences=4)


@pytest.fixture(scope="module")
def client(app):
    return TestClient(app)


@pytest.fixture(scope="module")
def made(client):
    """One motion of two sentences in the default formats."""
    answer = client.post("/api/generate", json={"sentences": TWO, "seed": 3})
    assert answer.status_code == 200, answer.text
    return answer.json()


def refused(answer, status: int | tuple, field: str) -> str:
    """The one-line error of a refused request, checked to name `field`."""
    statuses = (status,) if isinstance(status, int) else status
    assert answer.status_code in statuses, (answer.status_code, answer.text)
    body = answer.json()
    assert set(body) == {"error"}, body
    message = body["error"]
    assert "\n" not in message and "Traceback" not in message, message
    assert field in message, (field, message)
    return message


def folder_bytes(folder: Path) -> dict[str, bytes]:
    return {path.name: path.read_bytes() for path in sorted(folder.iterdir())}


def served_bytes(client, answer: dict) -> dict[str, bytes]:
    files = {}
    for name in answer["files"]:
        response = client.get(f"/api/motions/{answer['id']}/{name}")
        assert response.status_code == 200, (name, response.text)
        assert response.headers["content-type"] == SERVED_FILES[name]
        files[name] = response.content
    return files


def without_seconds(segments_json: bytes) -> dict:
    """segments.json with the seconds each edit took (the end of its line) taken out."""
    summary = json.loads(segments_json)
    summary["edits"] = [re.sub(r" \([0-9.]+ s\)$", "", edit) for edit in summary.get("edits", [])]
    return summary


# -- the routes ---------------------------------------------------------------------------------------------


def test_every_route_answers(client, made, generator):
    assert made["frames"] == 88 and [s["text"] for s in made["segments"]] == [WALK, WAVE]
    assert len(made["boundaries"]) == 1 and made["method"] == "concat" and made["seed"] == 3
    assert made["files"] == ["segments.json", "codes.npz", "joints.npy", "features.npy", "motion.bvh",
                             "motion.gif", "motion.html"]
    assert client.get(f"/api/motions/{made['id']}").json() == made
    files = served_bytes(client, made)
    joints = np.load(__import__("io").BytesIO(files["joints.npy"]))
    assert joints.shape == (88, 22, 3)
    summary = json.loads(files["segments.json"])
    assert summary["segments"] == made["segments"] and summary["boundaries"] == made["boundaries"]
    assert files["motion.gif"].startswith(b"GIF8") and files["motion.bvh"].startswith(b"HIERARCHY")
    assert client.get("/api/health").json() == {"status": "ok", "model": generator.model.fingerprint}
    from t2lm_jax.models.describe import describe_model

    assert client.get("/api/model").json() == json.loads(json.dumps(describe_model(generator.model)))
    schema = client.get("/openapi.json").json()
    assert {"/api/generate", "/api/motions/{motion_id}", "/api/motions/{motion_id}/{file_name}",
            "/api/motions/{motion_id}/edit", "/api/health", "/api/model"} <= set(schema["paths"])
    assert client.get("/docs").status_code == 200
    edited = client.post(f"/api/motions/{made['id']}/edit", json={"move": [2, 1]})
    assert edited.status_code == 200, edited.text
    body = edited.json()
    assert body["source"] == made["id"] and body["edit"].startswith("move sentence 2 to position 1")
    assert [s["text"] for s in body["segments"]] == [WAVE, WALK] and body["files"] == made["files"]
    assert client.post(f"/api/motions/{made['id']}/edit", json={"move": "2:1"}).json()["segments"] == \
        body["segments"]


def test_generate_and_edit_equal_the_cli_byte_for_byte(client, made, tmp_path):
    argv = ["t2lm", "generate", f"--text={WALK}", "--length=40", f"--text={WAVE}", "--length=48", "--seed=3"]
    assert cli.main(argv + [f"--out={tmp_path / 'generated'}"]) == 0
    expected = folder_bytes(tmp_path / "generated")
    served = served_bytes(client, made)
    manifest = expected.pop(".t2lm-manifest.json")
    assert served == expected
    assert sorted(json.loads(manifest)["entries"]) == sorted(made["files"])
    store = client.app.state.server.store
    assert (store.root / made["id"] / ".t2lm-manifest.json").read_bytes() == manifest  # not served, but the same

    edit = {"replace": 2, "text": "a person jumps twice", "frames": 44, "seed": 7}
    assert cli.main(["t2lm", "edit", f"--input={tmp_path / 'generated'}", f"--out={tmp_path / 'edited'}",
                     "--replace=2", f"--text={edit['text']}", "--length=44", "--seed=7"]) == 0
    answer = client.post(f"/api/motions/{made['id']}/edit", json=edit)
    assert answer.status_code == 200, answer.text
    expected = folder_bytes(tmp_path / "edited")
    expected.pop(".t2lm-manifest.json")
    served = served_bytes(client, answer.json())
    assert without_seconds(served.pop("segments.json")) == without_seconds(expected.pop("segments.json"))
    assert served == expected
    assert answer.json()["edits"][0].startswith("replace sentence 2, seed 7")


def test_concurrent_clients_get_what_a_request_alone_gets(client):
    requests = [{"sentences": [{"text": f"{text} {number}", "frames": 40}, {"text": WAVE, "frames": 48}],
                 "seed": number, "formats": ["npy"]}
                for number, text in enumerate(["a person walks", "a person jogs", "a person turns", "a person kicks",
                                               "a person sits", "a person bows", "a person claps", "a person hops"])]

    def joints(request) -> bytes:
        answer = client.post("/api/generate", json=request)
        assert answer.status_code == 200, answer.text
        return client.get(f"/api/motions/{answer.json()['id']}/joints.npy").content

    alone = [joints(request) for request in requests]
    together: list = [None] * len(requests)
    barrier = threading.Barrier(len(requests))

    def run(index):
        barrier.wait()
        together[index] = joints(requests[index])

    threads = [threading.Thread(target=run, args=(index,)) for index in range(len(requests))]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=120)
    assert together == alone
    assert len(set(alone)) == len(alone)


def test_markup_in_a_sentence_is_text(client):
    text = "a person waves <img src=x onerror=alert(1)> </script><script>alert(2)</script>"
    answer = client.post("/api/generate", json={"sentences": [{"text": text, "frames": 40}],
                                                "formats": ["html"]})
    assert answer.status_code == 200, answer.text
    body = answer.json()
    assert body["segments"][0]["text"] == text
    summary = json.loads(client.get(f"/api/motions/{body['id']}/segments.json").content)
    assert summary["segments"][0]["text"] == text
    page = client.get(f"/api/motions/{body['id']}/motion.html")
    assert page.headers["content-type"].startswith("text/html")
    html = page.text
    assert html.count("</script>") == len(re.findall(r"<script[\s>]", html)) == 2
    assert "<img src=x" not in html and "alert(2)</script>" not in html


# -- refusals -----------------------------------------------------------------------------------------------


def sentence(text=WALK, frames=40, **extra):
    return {"text": text, "frames": frames, **extra}


BAD_GENERATE = [
    ({"sentences": [sentence(), sentence(frames=400)]}, 400, "sentences[1].frames"),
    ({"sentences": [sentence(frames=20)]}, 400, "sentences[0].frames"),
    ({"sentences": [sentence(frames="40")]}, 422, "sentences[0].frames"),
    ({"sentences": [sentence(frames=40.0)]}, 422, "sentences[0].frames"),
    ({"sentences": [sentence(frames=True)]}, 422, "sentences[0].frames"),
    ({"sentences": [sentence(frames=10**40)]}, 422, "sentences[0].frames"),
    ({"sentences": [sentence(text="")]}, 422, "sentences[0].text"),
    ({"sentences": [sentence(text="  \t ")]}, 422, "sentences[0].text"),
    ({"sentences": [sentence(text="x" * 501)]}, 422, "sentences[0].text"),
    ({"sentences": [sentence(text=7)]}, 422, "sentences[0].text"),
    ({"sentences": [{"text": WALK}]}, 422, "sentences[0].frames"),
    ({"sentences": [sentence(colour="red")]}, 422, "sentences[0].colour"),
    ({"sentences": [sentence()], "colour": "red"}, 422, "colour"),
    ({"sentences": []}, 422, "sentences"),
    ({"sentences": "a person walks"}, 422, "sentences"),
    ({}, 422, "sentences"),
    ({"sentences": [sentence()] * 5}, 400, "sentences"),
    ({"sentences": [sentence(frames=188), sentence(frames=188)]}, 400, "max_frames"),
    ({"sentences": [sentence()], "seed": -1}, 422, "seed"),
    ({"sentences": [sentence()], "seed": 2**63}, 422, "seed"),
    ({"sentences": [sentence()], "seed": "0"}, 422, "seed"),
    ({"sentences": [sentence()], "temperature": 0}, 400, "temperature"),
    ({"sentences": [sentence()], "temperature": -1.5}, 400, "temperature"),
    ({"sentences": [sentence()], "temperature": "hot"}, 422, "temperature"),
    ({"sentences": [sentence()], "top_k": -1}, 400, "top_k"),
    ({"sentences": [sentence()], "top_k": 0.5}, 422, "top_k"),
    ({"sentences": [sentence()], "top_p": 0}, 400, "top_p"),
    ({"sentences": [sentence()], "top_p": 1.5}, 400, "top_p"),
    ({"sentences": [sentence()], "greedy": "yes"}, 422, "greedy"),
    ({"sentences": [sentence()], "method": "magic"}, 422, "method"),
    ({"sentences": [sentence()], "method": "transition"}, 400, "method"),
    ({"sentences": [sentence()], "blend_frames": 4}, 400, "blend_frames"),
    ({"sentences": [sentence(), sentence()], "method": "blend", "blend_frames": 41}, 400, "blend_frames"),
    ({"sentences": [sentence()], "formats": ["npy", "pdf"]}, 400, "formats"),
    ({"sentences": [sentence()], "formats": []}, 400, "formats"),
    ({"sentences": [sentence()], "formats": "npy"}, 422, "formats"),
]


@pytest.mark.parametrize("body, status, field", BAD_GENERATE, ids=[f"{n}-{c[2]}" for n, c in enumerate(BAD_GENERATE)])
def test_bad_generate_requests_are_refused_naming_the_field(client, app, body, status, field):
    refused(client.post("/api/generate", json=body), status, field)
    assert app.state.internal_errors == []


@pytest.mark.parametrize("content, content_type, field", [
    (b"{", "application/json", "not valid JSON"),
    (b'{"sentences": [', "application/json", "not valid JSON"),
    (b"", "application/json", "body"),
    (b"[1, 2]", "application/json", "JSON object"),
    (b'"text"', "application/json", "JSON object"),
    (b'{"sentences": [{"text": "a person walks", "frames": 40}]}', "text/plain", "Content-Type"),
    (b'{"sentences": [{"text": "a", "frames": 40}], "temperature": NaN}', "application/json", "temperature"),
    (b'{"sentences": [{"text": "a", "frames": 40}], "top_p": 1e999}', "application/json", "top_p"),
    (b'{"sentences": [{"text": "\\ud800 walks", "frames": 40}]}', "application/json", "sentences[0].text"),
    (b"\xff\xfe{", "application/json", "body: cannot be parsed"),
])
def test_malformed_bodies_are_refused(client, app, content, content_type, field):
    refused(client.post("/api/generate", content=content, headers={"content-type": content_type}), (400, 422), field)
    assert app.state.internal_errors == []


def test_a_body_over_the_limit_is_refused(client):
    big = json.dumps({"sentences": [sentence(text="x" * 400)] * 3000}).encode()
    refused(client.post("/api/generate", content=big, headers={"content-type": "application/json"}), 413, "body")


def test_bad_edits_and_ids_are_refused(client, app, made):
    blend = client.post("/api/generate", json={"sentences": TWO, "method": "blend", "formats": ["npy"]})
    assert blend.status_code == 200, blend.text
    edit = f"/api/motions/{made['id']}/edit"
    cases = [
        ({}, 400, "exactly one of"),
        ({"replace": 1, "delete": 2}, 400, "replace, delete"),
        ({"replace": 3}, 400, "replace: sentence 3 is not in 1..2"),
        ({"replace": 0}, 400, "replace"),
        ({"replace": "1"}, 422, "replace"),
        ({"replace": 1, "frames": 400}, 400, "frames"),
        ({"replace": 1, "text": " "}, 422, "text"),
        ({"replace": 1, "text": "x" * 501}, 422, "text"),
        ({"replace": 1, "seed": -5}, 422, "seed"),
        ({"insert": 4, "text": WALK, "frames": 40}, 400, "insert: position 4 is not in 1..3"),
        ({"insert": 1, "text": WALK}, 400, "frames"),
        ({"delete": 1, "text": WALK}, 400, "delete"),
        ({"delete": 1, "seed": 3}, 400, "seed"),
        ({"move": "1"}, 400, "move"),
        ({"move": "1:5"}, 400, "move: sentence 5 is not in 1..2"),
        ({"move": [1]}, 422, "move"),
        ({"move": [1, True]}, 422, "move"),
        ({"move": 12}, 422, "move"),
        ({"move": "1:2", "frames": 40}, 400, "move"),
        ({"delete": 1, "extra": 1}, 422, "extra"),
        ({"replace": 1, "formats": ["tiff"]}, 400, "formats"),
    ]
    for body, status, field in cases:
        refused(client.post(edit, json=body), status, field)
    refused(client.post(f"/api/motions/{blend.json()['id']}/edit", json={"delete": 1}), 400, "concat")
    for motion_id in ["nope", "a" * 22, "a" * 3000, made["id"].lower(), "%2e%2e", "..", "../..", "%2F"]:
        field = "motion" if motion_id.isalnum() else ""  # a path the client or the router resolves elsewhere
        refused(client.post(f"/api/motions/{motion_id}/edit", json={"delete": 1}), (404, 405), field)
        refused(client.get(f"/api/motions/{motion_id}/joints.npy"), 404, field)
        if motion_id == "../..":  # /api/motions/../.. is / itself: the studio page, nothing of the store
            page = client.get(f"/api/motions/{motion_id}")
            assert page.status_code == 200 and page.headers["content-type"].startswith("text/html")
            continue
        refused(client.get(f"/api/motions/{motion_id}"), 404, field)
    for name in ["../segments.json", "..%2Fsegments.json", ".t2lm-manifest.json", "joints.NPY", "motion.mp4"]:
        refused(client.get(f"/api/motions/{made['id']}/{name}"), 404, "")
    refused(client.get(f"/api/motions/{made['id']}/motion.mp4"), 404, "motion.mp4")
    refused(client.get("/api/nowhere"), 404, "/api/nowhere")
    refused(client.delete(f"/api/motions/{made['id']}"), 405, "DELETE")
    assert app.state.internal_errors == []


JSON_VALUES = st.recursive(st.none() | st.booleans() | st.integers(-10**20, 10**20) | st.floats() | st.text(max_size=8),
                           lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner,
                                                                                         max_size=3), max_leaves=6)
TEXTS = st.sampled_from([WALK, "", " ", "x" * 501, "<b>walks</b>", "\u0000", "a person\nwalks"]) | st.text(max_size=12)
FRAMES = st.one_of(st.integers(36, 188), st.integers(36, 188), st.integers(-5, 400))
SENTENCE = st.one_of(*[st.fixed_dictionaries({"text": st.sampled_from([WALK, WAVE]), "frames": FRAMES})] * 3,
                     st.fixed_dictionaries({"text": TEXTS, "frames": FRAMES}),
                     st.fixed_dictionaries({"text": TEXTS, "frames": FRAMES | JSON_VALUES}, optional={"extra": JSON_VALUES}))
SENTENCES = st.lists(SENTENCE, min_size=1, max_size=4)
FIELDS = {"seed": st.integers(-2, 2**64), "method": st.sampled_from(["concat", "independent", "blend", "transition",
                                                                      "x"]),
          "blend_frames": st.integers(-3, 100), "temperature": st.floats(), "top_k": st.integers(-3, 3),
          "top_p": st.floats(-1, 2), "greedy": st.booleans(), "strict": st.booleans(),
          "formats": st.lists(st.sampled_from(["npy", "gif", "bvh", "html", "x", ""]), max_size=3)}
BODIES = st.fixed_dictionaries(
    {"sentences": st.one_of(*[SENTENCES] * 7, JSON_VALUES)},
    optional={**{name: st.one_of(*[values] * 5, JSON_VALUES) for name, values in FIELDS.items()},
              "unknown": JSON_VALUES})


@pytest.fixture(scope="module")
def fuzz_client(generator):
    fuzz_app = create_app(generator, max_motions=2, max_frames=1, max_sentences=3)
    return fuzz_app, TestClient(fuzz_app)


@fuzz_settings(150)
@given(body=BODIES)
def test_fuzzed_generate_bodies_get_a_one_line_4xx(fuzz_client, body):
    fuzz_app, fuzz = fuzz_client
    try:
        content = json.dumps(body).encode()
    except ValueError:
        return
    answer = fuzz.post("/api/generate", content=content, headers={"content-type": "application/json"})
    assert 400 <= answer.status_code < 500, (answer.status_code, answer.text)
    message = answer.json()["error"]
    assert isinstance(message, str) and "\n" not in message and message
    event(f"{answer.status_code} {message.split(':')[0][:24]}")
    assert fuzz_app.state.internal_errors == []


def test_the_catch_all_answers_500_without_a_traceback(generator, monkeypatch):
    broken = create_app(generator, max_motions=2)
    monkeypatch.setattr(broken.state.server, "generate", lambda request: 1 / 0)
    answer = TestClient(broken, raise_server_exceptions=False).post("/api/generate", json={"sentences": TWO})
    assert answer.status_code == 500
    assert answer.json() == {"error": "internal error (ZeroDivisionError); the server's log has the details"}
    assert broken.state.internal_errors == ["ZeroDivisionError: division by zero"]


# -- the store ----------------------------------------------------------------------------------------------


def test_the_store_keeps_the_newest_motions(generator, tmp_path):
    store = MotionStore(tmp_path / "store", max_motions=2)
    small = create_app(generator, store=store)
    client = TestClient(small)
    ids = []
    for seed in range(3):
        answer = client.post("/api/generate", json={"sentences": TWO, "seed": seed, "formats": ["npy"]})
        assert answer.status_code == 200, answer.text
        ids.append(answer.json()["id"])
    refused(client.get(f"/api/motions/{ids[0]}"), 404, ids[0])
    refused(client.get(f"/api/motions/{ids[0]}/joints.npy"), 404, ids[0])
    refused(client.post(f"/api/motions/{ids[0]}/edit", json={"delete": 1}), 404, ids[0])
    assert sorted(entry.name for entry in (tmp_path / "store").iterdir()) == sorted(ids[1:])
    for motion_id in ids[1:]:
        assert client.get(f"/api/motions/{motion_id}/joints.npy").status_code == 200
    edited = client.post(f"/api/motions/{ids[1]}/edit", json={"delete": 1})
    assert edited.status_code == 200, edited.text
    assert edited.json()["files"] == ["segments.json", "codes.npz", "joints.npy", "features.npy"]
    assert store.ids() == [ids[2], edited.json()["id"]]
    (tmp_path / "store" / f".{ids[2]}.leftover.tmp").mkdir()
    again = MotionStore(tmp_path / "store", max_motions=1)  # a later server over the same folder
    assert again.ids() == [edited.json()["id"]]
    assert sorted(entry.name for entry in (tmp_path / "store").iterdir()) == [edited.json()["id"]]
    temporary = MotionStore(None, max_motions=1)
    assert temporary.root.is_dir()
    temporary.close()
    assert not temporary.root.exists()


# -- the command --------------------------------------------------------------------------------------------


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def test_the_serve_command_checks_its_flags(monkeypatch, capsys):
    import t2lm_jax.serve
    import t2lm_jax.serve.app

    assert cli.main(["t2lm", "serve", "--help"]) == 0
    help_text = capsys.readouterr().out
    for cap in ("--max_motions", "--max_frames", "--max_sentences", "500 characters", "127.0.0.1:8000",
                "reachable from the network", 'pip install -e ".[serve]"'):
        assert cap in help_text, cap
    for argv, field in [(["--port=0"], "--port"), (["--port=70000"], "--port"), (["--max_frames=0"], "--max_frames"),
                        (["--max_motions=-1"], "--max_motions"), (["--host="], "--host"), (["--store="], "--store")]:
        assert cli.main(["t2lm", "serve", *argv]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("t2lm serve: error:") and field in err and "\n" not in err, err
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        assert cli.main(["t2lm", "serve", f"--port={port}"]) == 2
        err = capsys.readouterr().err.strip()
        assert f"--port={port}: cannot listen" in err and "\n" not in err, err
    monkeypatch.setitem(sys.modules, "fastapi", None)
    assert cli.main(["t2lm", "serve"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == ('t2lm serve: error: the server needs the serve extra (fastapi is not installed): '
                   'pip install -e ".[serve]"'), err
    monkeypatch.delitem(sys.modules, "fastapi")

    served = []
    monkeypatch.setattr(t2lm_jax.serve.app, "create_app", lambda *args, **options: (args, options))

    def fake_serve(app, host, port, on_ready, on_stop, sock):
        served.append((app, host, port))
        on_ready(t2lm_jax.serve.url_of(host, port))
        sock.close()

    monkeypatch.setattr(t2lm_jax.serve, "serve", fake_serve)
    port = free_port()
    assert cli.main(["t2lm", "serve", f"--port={port}", "--max_motions=5"]) == 0
    out, err = capsys.readouterr()
    assert out.startswith(f"t2lm serve: http://127.0.0.1:{port} ") and out.count("\n") == 1 and err == ""
    assert served[-1][0] == ((None,), {"store": None, "max_motions": 5, "max_frames": 6000, "max_sentences": 64})
    assert cli.main(["t2lm", "serve", "--host=0.0.0.0", f"--port={free_port()}"]) == 0
    out, err = capsys.readouterr()
    assert "reachable from the network" in err and err.count("\n") == 1, err


def test_the_server_stops_on_sigint(tmp_path):
    port = free_port()
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    process = subprocess.Popen(["nice", "-n", "10", sys.executable, "-m", "t2lm_jax.cli", "serve", f"--port={port}",
                                f"--store={tmp_path / 'store'}"], cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        health = None
        while time.monotonic() < deadline and process.poll() is None:
            try:
                health = httpx.get(f"http://127.0.0.1:{port}/api/health", timeout=2)
                break
            except httpx.TransportError:
                time.sleep(0.3)
        assert health is not None and health.status_code == 200, process.poll()
        assert health.json()["status"] == "ok"
        answer = httpx.post(f"http://127.0.0.1:{port}/api/generate", timeout=60,
                            json={"sentences": TWO, "formats": ["npy"]})
        assert answer.status_code == 200, answer.text
        stopped = time.monotonic()
        process.send_signal(signal.SIGINT)
        out, err = process.communicate(timeout=20)
        assert time.monotonic() - stopped < 10
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    assert process.returncode in (0, 130), (process.returncode, out, err)
    assert "Traceback" not in out + err, err
    assert out.splitlines()[0].startswith(f"t2lm serve: http://127.0.0.1:{port} ")
    assert (tmp_path / "store" / answer.json()["id"] / "joints.npy").is_file()
