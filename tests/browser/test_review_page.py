"""The interactive review page (review.html) in headless Chromium, as a user drives it.

The page is the shared fixture's `sinew review --compare` output (python/tests/make_fixture.py):
60 frames, 4 cameras, solve A and a pose-only solve B. Run by CTest (tests/CMakeLists.txt).
"""
import base64
import os
import re
import shutil

import pytest

import webdriver

ARROW_LEFT, ARROW_RIGHT, HOME, END = "\ue012", "\ue014", "\ue011", "\ue010"


@pytest.fixture(scope="module")
def page_path():
    d = os.environ.get("SINEW_FIXTURE")
    assert d, "SINEW_FIXTURE is not set (run through ctest)"
    path = os.path.join(d, "review", "review.html")
    assert os.path.exists(path), path + ": missing (ctest runs python_fixture first)"
    return path


@pytest.fixture(scope="module")
def browser(page_path):
    assert webdriver.available(), "chromium and chromedriver are needed (scripts/setup.sh installs them)"
    b = webdriver.Browser()
    b.get("file://" + os.path.abspath(page_path))
    b.wait("return window.sinewReview && window.sinewReview.ready")
    yield b
    b.close()


def state(b):
    return b.run("const r = window.sinewReview; return {index: r.state.index, camera: r.state.camera, z: r.state.z,"
                 " draws: r.draws, drawn: r.drawn, layers: r.state.layers};")


def act(b, action, *args):
    """Does an action and waits until the page has drawn after it with everything it shows loaded."""
    draws = b.run("return window.sinewReview.draws")
    action(*args)
    b.wait("const r = window.sinewReview; return r.draws > %d && r.drawn.every(d => d.record && "
           "(d.plate || !r.meta.plates));" % draws)
    return state(b)


def set_frame(b, i):
    return act(b, b.run, "window.sinewReview.setFrame(arguments[0])", i)


def canvas_hash(b, k=0):
    """FNV-1a of the k-th view's pixels."""
    return b.run("const c = document.querySelectorAll('.view canvas')[arguments[0]];"
                 "const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;"
                 "let h = 2166136261; for (let i = 0; i < d.length; i++) { h ^= d[i]; h = Math.imul(h, 16777619); }"
                 "return h >>> 0;", k)


def test_page_is_self_contained(page_path):
    html = open(page_path, encoding="utf-8").read()
    assert "://" not in html  # no network: scripts, styles and data are inline
    assert re.search(r"<script[^>]* src=", html) is None
    assert re.search(r"<link[^>]* href=", html) is None
    plates = os.path.join(os.path.dirname(page_path), "page")
    assert sorted(os.listdir(plates)) == ["cam_lower_left", "cam_lower_right", "cam_upper_left", "cam_upper_right"]


def test_loads_without_console_errors(browser):
    s = state(browser)
    meta = browser.run("const m = window.sinewReview.meta; return {frames: m.frames.length, cameras: m.cameras.length,"
                       " solves: m.solves.length, ready_ms: window.sinewReview.readyMs};")
    print("review.html: %d frames, %d cameras, %d solves, first frame shown after %.0f ms"
          % (meta["frames"], meta["cameras"], meta["solves"], meta["ready_ms"]))
    assert meta == {"frames": 60, "cameras": 4, "solves": 2, "ready_ms": meta["ready_ms"]}
    assert s["drawn"][0]["plate"] and s["drawn"][0]["record"]
    errors = [e for e in browser.console() if e.get("level") == "SEVERE"]
    assert errors == []


def test_slider_changes_the_frame(browser):
    set_frame(browser, 0)
    r = browser.rect("#slider")
    s = act(browser, browser.click_at, r["x"] + 0.75 * r["width"], r["y"] + r["height"] / 2)
    assert abs(s["index"] - 0.75 * 59) <= 3, s["index"]
    label = browser.run("return document.getElementById('frameLabel').textContent")
    assert label.startswith("frame %d " % browser.run("return window.sinewReview.frame()"))
    assert abs(act(browser, browser.click_at, r["x"] + 0.1 * r["width"], r["y"] + r["height"] / 2)["index"]
               - 0.1 * 59) <= 3


def test_keys_change_the_frame(browser):
    browser.click("#views")  # focus the page, not a control
    assert act(browser, browser.keys, HOME)["index"] == 0
    before = canvas_hash(browser)
    assert act(browser, browser.keys, ARROW_RIGHT)["index"] == 1
    assert canvas_hash(browser) != before  # a new plate and overlay
    assert act(browser, lambda: browser.keys(ARROW_RIGHT, shift=True))["index"] == 11
    assert act(browser, browser.keys, ARROW_LEFT)["index"] == 10
    assert act(browser, browser.keys, END)["index"] == 59


def test_flagged_frames_are_jumps(browser):
    flagged = browser.run("return window.sinewReview.meta.flagged.map(f => f.frame)")
    assert flagged, "the fixture's review flags frames (--marker-px)"
    set_frame(browser, 0)
    s = act(browser, browser.keys, "n")
    frames = browser.run("return window.sinewReview.meta.frames")
    assert frames[s["index"]] == min(f for f in flagged if f > frames[0]) if any(f > frames[0] for f in flagged) \
        else frames[s["index"]] == flagged[0]
    assert frames[act(browser, browser.click, "#flagList li:last-child")["index"]] == flagged[-1]


LAYERS = ["mesh", "teeth", "eyes", "markers", "residuals"]


@pytest.mark.parametrize("key,layer", [(str(k + 1), l) for k, l in enumerate(LAYERS)])
def test_toggles_change_what_is_drawn(browser, key, layer):
    # This layer alone (the others off), on a frame where it has something to draw (teeth show
    # only with the mouth open).
    browser.run("for (const l of Object.keys(window.sinewReview.state.layers))"
                " document.getElementById('l_' + l).checked = window.sinewReview.state.layers[l] = (l === arguments[0]);",
                layer)
    s = None
    for i in list(range(0, 60, 3)):
        s = set_frame(browser, i)
        if s["drawn"][0][layer] > 0:
            break
    assert s["drawn"][0][layer] > 0, layer + " draws nothing on any frame"
    before = canvas_hash(browser)
    s = act(browser, browser.click, "#l_" + layer)  # the checkbox
    assert not s["layers"][layer]
    assert s["drawn"][0][layer] == 0 and s["drawn"][1][layer] == 0
    assert canvas_hash(browser) != before
    browser.click("#views")
    s = act(browser, browser.keys, key)  # the key turns it back on
    assert s["layers"][layer] and s["drawn"][0][layer] > 0
    assert canvas_hash(browser) == before
    browser.run("for (const l of Object.keys(window.sinewReview.state.layers))"
                " document.getElementById('l_' + l).checked = window.sinewReview.state.layers[l] = true;")


def test_camera_zoom_and_ab(browser):
    set_frame(browser, 30)
    browser.click("#views")
    camera = state(browser)["camera"]
    s = act(browser, browser.keys, "c")
    assert s["camera"] == (camera + 1) % 4
    r = browser.rect(".view canvas")
    z = s["z"]
    s = act(browser, browser.wheel, r["x"] + r["width"] / 2, r["y"] + r["height"] / 2, -300)
    assert s["z"] > 1.3 * z  # zoomed in about the pointer
    assert abs(act(browser, browser.keys, "0")["z"] - z) < 1e-9
    labels = browser.run("return [...document.querySelectorAll('.view .tag')].map(t => t.textContent)")
    assert len(labels) == 2 and labels[0].startswith("A: ") and labels[1].startswith("B: ")
    # B is the pose-only solve: its markers sit elsewhere than A's.
    assert s["drawn"][1]["markers"] > 0
    assert canvas_hash(browser, 0) != canvas_hash(browser, 1)


def test_screenshot_shows_the_overlay(browser):
    act(browser, browser.run, "window.sinewReview.state.camera = 2; window.sinewReview.setFrame(24)")
    png = browser.screenshot()
    out = os.environ.get("SINEW_SCREENSHOT")
    if out:
        os.makedirs(os.path.dirname(out), exist_ok=True)
        open(out, "wb").write(png)
    # Decoded by the browser itself: the plate region is not blank and holds overlay colours (the
    # plates are grey; the overlay is coloured).
    r = browser.rect(".view canvas")
    stats = browser.run_async("""
        const [src, r, done] = arguments;
        const img = new Image();
        img.onload = () => {
          const c = document.createElement('canvas');
          c.width = img.width; c.height = img.height;
          const g = c.getContext('2d');
          g.drawImage(img, 0, 0);
          const d = g.getImageData(r.x, r.y, r.width, r.height).data;
          let n = 0, sum = 0, sum2 = 0, coloured = 0;
          for (let i = 0; i < d.length; i += 4) {
            const l = 0.3 * d[i] + 0.59 * d[i + 1] + 0.11 * d[i + 2];
            n++; sum += l; sum2 += l * l;
            if (Math.max(d[i], d[i + 1], d[i + 2]) - Math.min(d[i], d[i + 1], d[i + 2]) > 60) coloured++;
          }
          done({width: img.width, height: img.height, mean: sum / n, std: Math.sqrt(sum2 / n - (sum / n) ** 2),
                coloured: coloured, pixels: n});
        };
        img.src = 'data:image/png;base64,' + src;""", base64.b64encode(png).decode(), r)
    print("screenshot %(width)dx%(height)d: view luminance mean %(mean).1f, std %(std).1f, "
          "%(coloured)d of %(pixels)d pixels overlay-coloured" % stats)
    assert stats["width"] >= 1200
    assert stats["std"] > 10  # not blank: the plate shows
    assert stats["coloured"] > 2000  # the overlay shows
