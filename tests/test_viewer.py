"""The HTML viewer in headless Chromium (Debian's chromium driven by playwright): it opens with no console error
and no request, is not blank, animates, shows the sentence playing, and its controls work."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from t2lm_jax.errors import T2LMError
from t2lm_jax.render.viewer import viewer_html, write_viewer

playwright_api = pytest.importorskip("playwright.sync_api")
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="no chromium on PATH (Debian: apt-get install chromium)")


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


def test_viewer_plays_in_headless_chromium(tmp_path):
    path = write_viewer(walking_motion(), tmp_path / "motion.html", 20,
                        [("a person walks forward", 0, 40), ("then waves both hands", 40, 80)])
    errors, requests = [], []
    with playwright_api.sync_playwright() as driver:
        browser = driver.chromium.launch(executable_path=CHROMIUM, headless=True, args=["--no-sandbox"])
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
