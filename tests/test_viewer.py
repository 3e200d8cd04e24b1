"""The HTML viewer in headless Chromium (Debian's chromium driven by playwright): it opens with no console error
and no request, is not blank, animates, shows the sentence playing, and its controls work; a sentence with a note
(outside what the model learned) is marked on the scrub bar and in the caption while it plays, and a note is
text, whatever it holds. The checks of the page's data need no browser."""

from __future__ import annotations

import json

import numpy as np
import pytest

from t2lm_jax.errors import T2LMError
from t2lm_jax.render.viewer import viewer_html, write_viewer

from browsers import browser_test, launch, playwright_api  # noqa: E402


def walking_motion(frames: int = 80) -> np.ndarray:
    """A stick figure of 22 joints walking forward 1.2 m and swinging its arms (metres, Y up)."""
    from t2lm_jax.motion.skeleton import T2M_SKELETON

    rest = np.zeros((22, 3))
    for joint, parent in enumerate(T2M_SKELETON.parents):
        if parent >= 0:
            rest[joint] = rest[parent] + T2M_SKELETON.target_offsets()[joint]
    rest[:, 1] -= rest[:, 1].min()
    t = np.arange(frames)[:, None]
    joints = np.repeat(rest[None], frames, axis=0)
    joints[..., 2] += 0.015 * t
    joints[:, 20:22, 2] += 0.2 * np.sin(t / 4.0) * np.array([1, -1])
    return joints


def test_page_is_self_contained_and_checks_its_input(tmp_path):
    page = viewer_html(walking_motion(), 20, [("walks </script> forward", 0, 40), ("waves", 40, 80)])
    assert "http://" not in page and "https://" not in page and "<link" not in page and " src=" not in page
    assert page.count("</script>") == 2  # the caption's "</script>" is escaped inside the JSON block
    data = json.loads(page.split('<script type="application/json" id="motion">')[1].split("</script>")[0])
    assert data["frames"] == 80 and len(data["positions"]) == 80 * 22 * 3 and data["segments"][0]["end"] == 40
    np.testing.assert_array_equal(np.asarray(data["positions"]).reshape(80, 22, 3),
                                  np.rint(walking_motion() * 1000))
    with pytest.raises(T2LMError, match=r"\.html"):
        write_viewer(walking_motion(), tmp_path / "motion.txt")
    with pytest.raises(T2LMError, match="segments"):
        write_viewer(walking_motion(), tmp_path / "m.html", segments=[("a", 0, 200)])
    assert not (tmp_path / "m.html").exists()


@browser_test
def test_viewer_plays_in_headless_chromium(tmp_path):
    path = write_viewer(walking_motion(), tmp_path / "motion.html", 20,
                        [("a person walks forward", 0, 40), ("then waves both hands", 40, 80)])
    errors, requests = [], []
    with playwright_api.sync_playwright() as driver:
        browser = launch(driver)
        page = browser.new_page(viewport={"width": 900, "height": 700})
        page.on("console", lambda message: errors.append(message.text) if message.type == "error" else None)
        page.on("pageerror", lambda error: errors.append(str(error)))
        page.on("request", lambda request: requests.append(request.url))
        page.goto(path.as_uri())
        page.wait_for_function("Number(document.body.dataset.frame) > 5", timeout=10_000)
        first = int(page.evaluate("document.body.dataset.frame"))
        shot = page.screenshot()
        page.wait_for_timeout(400)
        later = int(page.evaluate("document.body.dataset.frame"))
        caption = page.inner_text("#caption")
        # Not blank: the canvas has many non-white pixels in several colours.
        pixels = page.evaluate("""() => { const c = document.getElementById('view');
            const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data; let ink = 0; const colours = new Set();
            for (let i = 0; i < d.length; i += 4) { if (d[i] < 200 || d[i+1] < 200 || d[i+2] < 200) { ink++;
              colours.add((d[i] >> 5) * 64 + (d[i+1] >> 5) * 8 + (d[i+2] >> 5)); } }
            return [ink, colours.size]; }""")
        # Space pauses; the scrub bar seeks (the caption follows); space plays again.
        page.keyboard.press("Space")
        paused_at = int(page.evaluate("document.body.dataset.frame"))
        page.wait_for_timeout(300)
        still = int(page.evaluate("document.body.dataset.frame"))
        page.eval_on_selector("#scrub", "(el) => { el.value = '60'; el.dispatchEvent(new Event('input')); }")
        page.wait_for_timeout(100)
        seeked = int(page.evaluate("document.body.dataset.frame"))
        seeked_caption = page.inner_text("#caption")
        page.mouse.move(450, 300)
        page.mouse.wheel(0, 400)
        browser.close()
    assert errors == [] and [url for url in requests if not url.startswith("file://")] == []
    assert later != first  # it animates
    assert caption in ("a person walks forward", "then waves both hands")
    assert pixels[0] > 2000 and pixels[1] >= 4, pixels
    assert still == paused_at and seeked == 60 and seeked_caption == "then waves both hands"
    assert len(shot) > 10_000


def test_flagged_boundaries_are_marked_on_the_scrub_bar():
    from t2lm_jax.render.viewer import viewer_html

    joints = np.zeros((40, 22, 3))
    joints[:, :, 1] = np.linspace(0, 1.7, 22)
    page = viewer_html(joints, 20.0, [("one", 0, 20), ("two", 20, 40)],
                       boundaries=[{"frame": 20, "flags": ["peak_jerk", "root_speed_jump"]},
                                   {"frame": 30, "flags": []}])
    data = json.loads(page.split('<script type="application/json" id="motion">')[1].split("</script>")[0])
    assert data["flagged"] == [{"frame": 20, "text": "transition at 1.00 s outside the training data: "
                                                     "peak_jerk, root_speed_jump"}]


def page_data(page: str) -> dict:
    return json.loads(page.split('<script type="application/json" id="motion">')[1].split("</script>")[0])


NOTE = "outside what this model learned; nearest: 'a person sits down on the floor' 0.61"
THREE = [("a person walks forward", 0, 30), ("a person swims", 30, 60), ("then waves both hands", 60, 80)]


def open_page(driver, path):
    """A headless page at `path` and the list its console errors and page errors go to."""
    errors = []
    browser = launch(driver)
    page = browser.new_page(viewport={"width": 900, "height": 700})
    page.on("console", lambda message: errors.append(message.text) if message.type == "error" else None)
    page.on("pageerror", lambda error: errors.append(str(error)))
    page.goto(path.as_uri())
    page.wait_for_function("document.body.dataset.frame !== undefined", timeout=10_000)
    page.keyboard.press("Space")  # paused: the frame is where the scrub bar puts it
    return browser, page, errors


def seek(page, frame: int) -> None:
    page.eval_on_selector("#scrub", f"(el) => {{ el.value = '{frame}'; el.dispatchEvent(new Event('input')); }}")
    page.wait_for_function(f"document.body.dataset.frame === '{frame}'", timeout=5_000)


def caption_state(page) -> tuple[str, str | None, int]:
    """The caption's text, its data-outside attribute and how many note elements it holds."""
    return (page.inner_text("#caption"), page.get_attribute("#caption", "data-outside"),
            page.locator("#caption .outside-note").count())


@browser_test
def test_a_sentence_outside_what_the_model_learned_is_marked_in_chromium(tmp_path):
    path = write_viewer(walking_motion(), tmp_path / "motion.html", 20, THREE, notes=[None, NOTE, None])
    with playwright_api.sync_playwright() as driver:
        browser, page, errors = open_page(driver, path)
        bar = page.evaluate("""() => [...document.querySelectorAll('#segments .seg')].map((el) => ({
            outside: el.classList.contains('outside'), attribute: el.dataset.outside || null, title: el.title,
            text: el.innerText, image: getComputedStyle(el).backgroundImage,
            colour: getComputedStyle(el).backgroundColor }))""")
        seek(page, 10)
        first = caption_state(page)
        seek(page, 45)
        second = caption_state(page)
        note_text = page.inner_text("#caption .outside-note")
        seek(page, 70)
        third = caption_state(page)
        seek(page, 30)  # the first frame of sentence 2 again, from sentence 3
        again = caption_state(page)
        browser.close()
    assert errors == []
    assert [segment["outside"] for segment in bar] == [False, True, False]
    assert [segment["attribute"] for segment in bar] == [None, "true", None]
    assert NOTE in bar[1]["title"] and bar[1]["title"].startswith("a person swims")
    assert bar[0]["title"] == "a person walks forward" and bar[2]["title"] == "then waves both hands"
    assert bar[1]["text"].startswith("?") and "gradient" in bar[1]["image"]  # hatched, a "?" first
    assert bar[0]["image"] == bar[2]["image"] == "none" and bar[0]["text"] == "a person walks forward"
    assert all(segment["colour"] not in ("", "rgba(0, 0, 0, 0)") for segment in bar)  # still coloured
    assert first == ("a person walks forward", None, 0)
    assert second[0].startswith("a person swims \u2014") and second[0].endswith(NOTE) and second[1:] == ("true", 1)
    assert note_text == NOTE
    assert third == ("then waves both hands", None, 0)
    assert again == second


@browser_test
def test_a_note_is_text_whatever_it_holds(tmp_path):
    note = "</script><b>x</b>\"' <!--<script> & \u2028 end"
    sentences = [("one </script><i>y</i>", 0, 40), ("two", 40, 80)]
    path = write_viewer(walking_motion(), tmp_path / "motion.html", 20, sentences, notes=[note, None])
    assert page_data(path.read_text(encoding="utf-8"))["segments"][0]["note"] == note
    with playwright_api.sync_playwright() as driver:
        browser, page, errors = open_page(driver, path)
        seek(page, 5)
        state = caption_state(page)
        note_text = page.inner_text("#caption .outside-note")
        title = page.get_attribute("#segments .seg.outside", "title")
        injected = page.evaluate("document.querySelectorAll('#caption b, #caption i, #segments b, #segments i').length")
        seek(page, 50)  # the page goes on working: the next sentence, then playing again
        after = caption_state(page)
        page.keyboard.press("Space")
        page.wait_for_function("document.body.dataset.frame !== '50'", timeout=5_000)
        browser.close()
    assert errors == []
    assert state[0].startswith("one </script><i>y</i> \u2014") and state[1:] == ("true", 1)
    assert note_text.replace("\u2028", "\n").split() == note.replace("\u2028", "\n").split()
    assert title.endswith(note) and injected == 0
    assert after == ("two", None, 0)


def test_notes_are_one_per_segment(tmp_path):
    joints = walking_motion()
    with pytest.raises(T2LMError, match=r"notes: 2 notes for 3 segments"):
        viewer_html(joints, 20, THREE, notes=[None, NOTE])
    with pytest.raises(T2LMError, match=r"notes: 4 notes for 3 segments"):
        write_viewer(joints, tmp_path / "m.html", 20, THREE, notes=[None, NOTE, None, None])
    with pytest.raises(T2LMError, match=r"notes: 1 notes for 0 segments"):
        viewer_html(joints, 20, None, notes=[NOTE])
    with pytest.raises(T2LMError, match=r"notes\[1\]"):
        viewer_html(joints, 20, THREE, notes=[None, 0.61, None])
    with pytest.raises(T2LMError, match="notes"):
        viewer_html(joints, 20, THREE, notes=NOTE)
    assert not (tmp_path / "m.html").exists()
    for empty in ((), [], None):  # no notes: every sentence known, the page as before
        assert [s["note"] for s in page_data(viewer_html(joints, 20, THREE, notes=empty))["segments"]] == [None] * 3
    assert [s["note"] for s in page_data(viewer_html(joints, 20, THREE, notes=("", NOTE, None)))["segments"]] \
        == [None, NOTE, None]


def test_write_motion_files_passes_the_notes_to_the_viewer(tmp_path):
    from t2lm_jax.render.formats import write_motion_files

    written = write_motion_files(tmp_path, walking_motion(), 20.0, THREE, formats=("html",),
                                 notes=[None, NOTE, None])
    assert written == ["motion.html"]
    data = page_data((tmp_path / "motion.html").read_text(encoding="utf-8"))
    assert [(s["text"], s["note"]) for s in data["segments"]] == [(text, note) for (text, _, _), note
                                                                  in zip(THREE, [None, NOTE, None])]
    (tmp_path / "motion.html").unlink()
    write_motion_files(tmp_path, walking_motion(), 20.0, THREE, formats=("html",))
    assert [s["note"] for s in page_data((tmp_path / "motion.html").read_text(encoding="utf-8"))["segments"]] \
        == [None] * 3
