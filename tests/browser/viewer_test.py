#!/usr/bin/python3
"""The viewer page in headless Chromium: a real (tiny-model) edit, written by
`blendedpc view`, drawn by three.js. Checks that the canvas draws the cloud
(pixels off the white background inside the view's centre, none at its
edges), that the before/after toggle and the blend slider change what is
drawn, that the highlight paints the edited part red, and that a parent folder
of two edits gives a grid of two canvases.

usage: viewer_test.py BLENDEDPC MAKE_TINY_WEIGHTS WORK_DIR"""
import os
import shutil
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import browser  # noqa: E402


def main():
    bin_, tool, work = sys.argv[1:4]
    if not os.path.exists("/usr/share/javascript/three/three.min.js"):
        browser.skip("libjs-three not installed (apt-get install libjs-three)")
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(work)
    models = browser.tiny_models(tool, work)
    chair = os.path.join(work, "chair.ply")
    labels = os.path.join(work, "labels.txt")
    browser.write_chair(chair, labels_path=labels)  # the tiny segmenter's labels are arbitrary
    run_dir = os.path.join(work, "run")
    for prompt, part in (("shorter legs", "leg"), ("a thicker seat", "seat")):
        out = os.path.join(run_dir, prompt.replace(" ", "-"))
        browser.run([bin_, "edit", "--quiet", "--in", chair, "--category", "chair", "--prompt", prompt, "--part", part,
                     "--labels", labels, "--models", models, "--out", out, "--steps", "8", "--t-r", "4", "--upsample-steps", "4"])
    one = os.path.join(work, "one.html")
    grid = os.path.join(work, "grid.html")
    browser.run([bin_, "view", os.path.join(run_dir, "shorter-legs"), "--out", one])
    browser.run([bin_, "view", run_dir, "--out", grid])

    d = browser.start_browser()
    try:
        d.get("file://" + one)
        deadline = time.time() + 60
        while time.time() < deadline and not d.execute_script("return !!(window.bpcViewer && window.bpcViewer.ready)"):
            time.sleep(0.2)
        assert d.execute_script("return !!(window.bpcViewer && window.bpcViewer.ready)"), \
            "viewer not ready: " + d.find_element("id", "error").text
        assert d.execute_script("return window.bpcViewer.cells") == 1

        after = browser.ink(d, "canvas-0")
        print("after:", after)
        total = after["width"] * after["height"]
        # The tiny models' output is noise about the shape: it draws, but may leave the frame.
        assert after["inside"] > 0.01 * total, after
        browser.snap(d, "canvas-0", "after")

        d.find_element("id", "toggle").click()
        assert d.execute_script("return window.bpcViewer.state.blend") == 0
        before = browser.ink(d, "canvas-0")
        print("before:", before)
        # The input is fitted to radius 0.4 and seen from 2.9 away with a 25 degree view:
        # it lies in the central 80% of the canvas, and covers a fair part of it.
        assert before["inside"] > 0.01 * total and before["outside"] == 0, before
        browser.snap(d, "canvas-0", "before")
        changed = browser.diff(d, "before", "after")
        print("toggle: %d of %d pixels change" % (changed, total))
        assert changed > 0.002 * total

        # Highlight (on the input): the edited part turns red.
        plain = browser.ink(d, "canvas-0")["red"]
        d.find_element("id", "highlight").click()
        lit = browser.ink(d, "canvas-0")
        print("red pixels: %d plain, %d highlighted" % (plain, lit["red"]))
        assert lit["red"] > plain + 0.002 * total

        d.find_element("id", "highlight").click()  # off again

        # The slider half way: a third picture, different from both ends.
        d.execute_script("var s = document.getElementById('blend'); s.value = 50;"
                         "s.dispatchEvent(new Event('input'));")
        assert abs(d.execute_script("return window.bpcViewer.state.blend") - 0.5) < 1e-9
        browser.snap(d, "canvas-0", "half")
        a, b = browser.diff(d, "half", "before"), browser.diff(d, "half", "after")
        print("slider at 50%%: %d pixels differ from before, %d from after" % (a, b))
        assert a > 0.001 * total and b > 0.001 * total

        # Point size: bigger points cover more pixels.
        d.find_element("id", "toggle").click()  # to the input, fitted to the frame
        small = browser.ink(d, "canvas-0")
        d.execute_script("var s = document.getElementById('size'); s.value = 30; s.dispatchEvent(new Event('input'));")
        big = browser.ink(d, "canvas-0")
        print("point size 12 -> 30: %d -> %d pixels drawn" % (small["inside"], big["inside"]))
        assert big["inside"] > small["inside"] * 1.2, (big, small)

        # Copy and masked views draw too.
        for view in ("copy", "masked"):
            d.find_element("id", "show-" + view).click()
            r = browser.ink(d, "canvas-0")
            assert r["inside"] > 0.01 * total, (view, r)

        # The page says what the edit was.
        text = d.find_element("id", "cell-0").text
        print("caption:", text.replace("\n", " | "))
        assert "shorter legs" in text and "part: leg" in text and "t_r 4" in text and "total" in text

        # The parent folder: two prompts side by side.
        d.get("file://" + grid)
        deadline = time.time() + 60
        while time.time() < deadline and not d.execute_script("return !!(window.bpcViewer && window.bpcViewer.ready)"):
            time.sleep(0.2)
        assert d.execute_script("return window.bpcViewer.cells") == 2
        for i in (0, 1):
            r = browser.ink(d, "canvas-%d" % i)
            assert r["inside"] > 0.01 * total, (i, r)
        assert "a thicker seat" in d.find_element("id", "cell-0").text  # sorted by folder name
        print("PASS")
    finally:
        d.quit()


if __name__ == "__main__":
    main()
