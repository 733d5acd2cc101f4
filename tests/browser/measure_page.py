"""Times a review page in headless Chromium (docs/benchmarks.md, "The interactive review page").

Usage: measure_page.py REVIEW_HTML [SCREENSHOT_PNG]
Prints the page's size, when its first frame was shown (plate and overlay drawn), the time to
step one frame with the arrow key and to jump across the shot (each until the new plate and
overlay are drawn), and any console errors.
"""
import os
import sys
import time

sys.path.insert(0, os.path.dirname(__file__))
import webdriver  # noqa: E402

SETTLED = ("const r = window.sinewReview; return r.draws > arguments[0] && r.drawn.every(d => d.record && "
           "(d.plate || !r.meta.plates));")


def until_drawn(b, action):
    draws = b.run("return window.sinewReview.draws")
    start = time.monotonic()
    action()
    while not b.run(SETTLED, draws):
        time.sleep(0.002)
    return time.monotonic() - start


def main():
    path = os.path.abspath(sys.argv[1])
    b = webdriver.Browser()
    try:
        start = time.monotonic()
        b.get("file://" + path)
        b.wait("return window.sinewReview && window.sinewReview.ready", timeout=120)
        wall = time.monotonic() - start
        meta = b.run("const m = window.sinewReview.meta; return {frames: m.frames.length, cameras: m.cameras.length,"
                     " solves: m.solves.length, ready_ms: window.sinewReview.readyMs,"
                     " dom_ms: performance.getEntriesByType('navigation')[0].domContentLoadedEventEnd};")
        print("%s: %.1f MB, %d frames x %d cameras, %d solve(s)" % (path, os.path.getsize(path) / 1e6, meta["frames"],
                                                                     meta["cameras"], meta["solves"]))
        print("fresh browser: DOMContentLoaded %.0f ms; first frame shown %.0f ms after navigation (%.2f s wall through WebDriver)"
              % (meta["dom_ms"], meta["ready_ms"], wall))
        # Again in the warm browser (a reload: what a user sees opening the page a second time).
        b.get("about:blank")
        start = time.monotonic()
        b.get("file://" + path)
        b.wait("return window.sinewReview && window.sinewReview.ready", timeout=120)
        wall = time.monotonic() - start
        warm = b.run("return [performance.getEntriesByType('navigation')[0].domContentLoadedEventEnd,"
                     " window.sinewReview.readyMs]")
        print("reloaded: DOMContentLoaded %.0f ms; first frame shown %.0f ms (%.2f s wall)" % (warm[0], warm[1], wall))
        b.click("#views")
        steps = [until_drawn(b, lambda: b.keys("\ue014")) for _ in range(30)]
        steps.sort()
        print("arrow key, one frame: median %.1f ms, max %.1f ms (30 steps)" % (1e3 * steps[15], 1e3 * steps[-1]))
        jumps = []
        for k in range(10):
            target = (k * 97 + 500) % meta["frames"]
            jumps.append(until_drawn(b, lambda: b.run("window.sinewReview.setFrame(arguments[0])", target)))
        jumps.sort()
        print("jump across the shot: median %.1f ms, max %.1f ms (10 jumps)" % (1e3 * jumps[5], 1e3 * jumps[-1]))
        cams = [until_drawn(b, lambda: b.keys("c")) for _ in range(meta["cameras"])]
        print("camera switch: max %.1f ms" % (1e3 * max(cams)))
        if len(sys.argv) > 2:
            open(sys.argv[2], "wb").write(b.screenshot())
        errors = [e for e in b.console() if e.get("level") == "SEVERE"]
        print("console errors: %d" % len(errors))
        for e in errors[:5]:
            print("  " + e.get("message", ""))
    finally:
        b.close()


if __name__ == "__main__":
    main()
