#!/usr/bin/python3
"""Headless-Chromium screenshot of a viewer page (for docs/images):
screenshot.py PAGE.html OUT.png [WIDTH HEIGHT] [JS to run first]."""
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import browser  # noqa: E402

page, out = sys.argv[1], sys.argv[2]
w, h = (int(sys.argv[3]), int(sys.argv[4])) if len(sys.argv) > 4 else (1100, 700)
d = browser.start_browser(w, h)
try:
    d.get("file://" + os.path.abspath(page))
    deadline = time.time() + 60
    while time.time() < deadline and not d.execute_script("return !!(window.bpcViewer && window.bpcViewer.ready)"):
        time.sleep(0.2)
    if len(sys.argv) > 5:
        d.execute_script(sys.argv[5])
    time.sleep(0.5)
    d.save_screenshot(out)
    print("wrote", out)
finally:
    d.quit()
