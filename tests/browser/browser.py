"""Shared pieces of the browser tests: headless Chromium through Selenium,
the tiny models, a generated chair, pixel checks read back from the page.

Every test exits 77 (CTest: skipped) with a message when Chromium,
chromedriver or Selenium is absent (Debian: apt-get install chromium
chromium-driver python3-selenium)."""
import os
import shutil
import subprocess
import sys

SKIP = 77


def skip(msg):
    print("SKIP: " + msg)
    sys.exit(SKIP)


def chromium_paths():
    browser = next((p for p in ("/usr/bin/chromium", "/usr/bin/chromium-browser") if os.path.exists(p)), None)
    driver = shutil.which("chromedriver") or ("/usr/bin/chromedriver" if os.path.exists("/usr/bin/chromedriver") else None)
    return browser, driver


def start_browser(width=1280, height=900):
    browser, driver = chromium_paths()
    if not browser or not driver:
        skip("Chromium or chromedriver not installed (apt-get install chromium chromium-driver)")
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        skip("Selenium not installed (apt-get install python3-selenium)")
    opts = webdriver.ChromeOptions()
    opts.binary_location = browser
    for a in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--use-angle=swiftshader",
              "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist", "--force-device-scale-factor=1",
              "--window-size=%d,%d" % (width, height)):
        opts.add_argument(a)
    d = webdriver.Chrome(service=Service(driver), options=opts)
    d.set_page_load_timeout(60)
    d.set_script_timeout(60)
    return d


def run(cmd, **kw):
    """Runs a command, failing the test with its output when it fails."""
    r = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=kw.pop("timeout", 600), **kw)
    if r.returncode != 0:
        print("command failed (%d): %s\n%s" % (r.returncode, " ".join(map(str, cmd)), r.stdout))
        sys.exit(1)
    return r.stdout


def tiny_models(tool, work):
    d = os.path.join(work, "tiny-models")
    if not os.path.exists(os.path.join(d, "inpaint-e-chair.safetensors")):
        run([tool, "--out", d])
    return d


def write_chair(path, n=3000, labels_path=None):
    """A chair of boxes (seat, back, four legs), Y up, ASCII PLY, deterministic;
    with labels_path, its part labels one per line (BlendedPC's chair table:
    back 0, seat 1, leg 2)."""
    import random
    g = random.Random(7)
    boxes = [(-0.25, 0.25, 0.40, 0.46, -0.25, 0.25), (-0.25, 0.25, 0.46, 1.00, -0.25, -0.20),
             (-0.25, -0.20, 0.0, 0.40, -0.25, -0.20), (0.20, 0.25, 0.0, 0.40, -0.25, -0.20),
             (-0.25, -0.20, 0.0, 0.40, 0.20, 0.25), (0.20, 0.25, 0.0, 0.40, 0.20, 0.25)]
    labels = [1, 0, 2, 2, 2, 2]
    if labels_path:
        with open(labels_path, "w") as f:
            f.write("".join("%d\n" % labels[i % len(boxes)] for i in range(n)))
    with open(path, "w") as f:
        f.write("ply\nformat ascii 1.0\nelement vertex %d\nproperty float x\nproperty float y\nproperty float z\nend_header\n" % n)
        for i in range(n):
            b = boxes[i % len(boxes)]
            f.write("%.6f %.6f %.6f\n" % tuple(b[2 * k] + g.random() * (b[2 * k + 1] - b[2 * k]) for k in range(3)))


# JS: counts the pixels of canvas `id` that differ from white, inside the
# central box (a fraction `inner` of each side) and outside it, and a digest of
# every pixel, and the number of strongly red pixels (the highlight colour).
INK_JS = """
var c = document.getElementById(arguments[0]), inner = arguments[1];
var g = document.createElement('canvas'); g.width = c.width; g.height = c.height;
var x = g.getContext('2d'); x.drawImage(c, 0, 0);
var d = x.getImageData(0, 0, c.width, c.height).data;
var w = c.width, h = c.height, x0 = w * (1 - inner) / 2, x1 = w - x0, y0 = h * (1 - inner) / 2, y1 = h - y0;
var ins = 0, out = 0, red = 0, hash = 0;
for (var y = 0; y < h; ++y) for (var i = 0; i < w; ++i) {
  var k = 4 * (y * w + i), r = d[k], gg = d[k + 1], b = d[k + 2];
  hash = (hash * 31 + r * 7 + gg * 3 + b) >>> 0;
  if (r < 245 || gg < 245 || b < 245) { if (i >= x0 && i < x1 && y >= y0 && y < y1) ++ins; else ++out; }
  if (r > 180 && gg < 80 && b < 80) ++red;
}
return {inside: ins, outside: out, red: red, hash: hash, width: w, height: h};
"""


def ink(driver, canvas_id, inner=0.8):
    return driver.execute_script(INK_JS, canvas_id, inner)


# JS: keeps a copy of canvas `id`'s pixels under a name (snap), and counts the
# pixels where two kept copies differ (diff).
SNAP_JS = """
var c = document.getElementById(arguments[0]);
var g = document.createElement('canvas'); g.width = c.width; g.height = c.height;
var x = g.getContext('2d'); x.drawImage(c, 0, 0);
window.__snaps = window.__snaps || {};
window.__snaps[arguments[1]] = x.getImageData(0, 0, c.width, c.height).data;
return c.width * c.height;
"""
DIFF_JS = """
var a = window.__snaps[arguments[0]], b = window.__snaps[arguments[1]], n = 0;
for (var k = 0; k < a.length; k += 4)
  if (a[k] != b[k] || a[k + 1] != b[k + 1] || a[k + 2] != b[k + 2]) ++n;
return n;
"""


def snap(driver, canvas_id, name):
    return driver.execute_script(SNAP_JS, canvas_id, name)


def diff(driver, a, b):
    return driver.execute_script(DIFF_JS, a, b)
