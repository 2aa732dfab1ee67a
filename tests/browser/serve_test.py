#!/usr/bin/python3
"""`blendedpc serve` in headless Chromium, on the tiny models: upload a chair,
see it segmented, see the part the prompt names, run an edit and watch its
progress, download output.ply and compare it byte for byte with the CLI's
output.ply for the same options and seed; a bad upload shows a clear error on
the page and the server keeps answering; a cancelled edit leaves no output.
The server binds 127.0.0.1 on a free port and is always stopped.

usage: serve_test.py BLENDEDPC MAKE_TINY_WEIGHTS WORK_DIR"""
import json
import os
import shutil
import subprocess
import sys
import time
import urllib.request

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import browser  # noqa: E402


def wait(what, fn, timeout):
    deadline = time.time() + timeout
    while time.time() < deadline:
        v = fn()
        if v:
            return v
        time.sleep(0.2)
    raise AssertionError("timed out after %d s waiting for %s" % (timeout, what))


def main():
    bin_, tool, work = sys.argv[1:4]
    if not os.path.exists("/usr/share/javascript/three/three.min.js"):
        browser.skip("libjs-three not installed (apt-get install libjs-three)")
    r = subprocess.run([bin_, "serve", "--help"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if r.returncode != 0:
        browser.skip("blendedpc serve not built (cpp-httplib missing?)")
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(work)
    models = browser.tiny_models(tool, work)
    chair = os.path.join(work, "chair.ply")
    browser.write_chair(chair)
    bad = os.path.join(work, "broken.ply")
    with open(bad, "w") as f:
        f.write("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nend_header\n1\nnot-a-number\n")

    serve_work = os.path.join(work, "serve")
    proc = subprocess.Popen([bin_, "serve", "--port", "0", "--host", "127.0.0.1", "--models", models,
                             "--work-dir", serve_work, "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    d = None
    try:
        line = proc.stdout.readline()  # "blendedpc serve: http://127.0.0.1:PORT/ (Ctrl-C stops)"
        assert "http://127.0.0.1:" in line, "no URL from serve: " + line + (proc.stdout.read() if proc.poll() is not None else "")
        url = line.split()[2]
        print("server:", url)
        info = json.load(urllib.request.urlopen(url + "api/info", timeout=10))
        assert "chair" in [c["name"] for c in info["categories"]]

        d = browser.start_browser(1400, 1000)
        d.get(url)
        wait("the categories", lambda: len(d.find_elements("css selector", "#category option")) > 1, 30)

        # A bad upload: a clear error on the page, the server still answering.
        d.find_element("id", "file").send_keys(bad)
        d.find_element("id", "load").click()
        err = wait("the upload error", lambda: d.find_element("id", "shape-error").text, 30)
        print("bad upload:", err)
        assert err.startswith("blendedpc: error:") and "broken.ply" in err, err
        assert proc.poll() is None
        assert json.load(urllib.request.urlopen(url + "api/info", timeout=10))["categories"]
        shapes_dir = os.path.join(serve_work, "shapes")
        assert not os.path.isdir(shapes_dir) or not os.listdir(shapes_dir), "the rejected upload was kept"

        # The chair: uploaded, segmented, shown by part.
        d.execute_script("document.getElementById('file').value = '';")
        d.find_element("id", "file").send_keys(chair)
        d.find_element("css selector", "#category option[value=chair]").click()
        d.execute_script("document.getElementById('seed').value = '3';")
        d.find_element("id", "load").click()
        status = wait("the shape", lambda: d.find_element("id", "shape-status").text if "parts:" in
                      d.find_element("id", "shape-status").text else None, 60)
        print("shape:", status)
        assert "chair" in status and "3000 points" in status
        assert d.find_element("id", "shape-error").text == ""
        d.switch_to.frame(d.find_element("id", "shape-view"))
        wait("the shape viewer", lambda: d.execute_script("return !!(window.bpcViewer && window.bpcViewer.ready)"), 60)
        assert d.execute_script("return window.bpcViewer.state.show") == "parts"
        r = browser.ink(d, "canvas-0")
        assert r["inside"] > 0.01 * r["width"] * r["height"], r
        assert "(" in d.find_element("id", "legend-0").text  # "name (count)" per part found
        d.switch_to.default_content()

        # The part the prompt names, before running. The tiny segmenter labels points
        # arbitrarily: when it finds no leg, the edit names a part it did find.
        d.find_element("id", "prompt").send_keys("shorter legs")
        found = wait("the part", lambda: d.find_element("id", "part-found").text if "part:" in
                     d.find_element("id", "part-found").text else None, 30)
        print("part:", found)
        assert found.startswith("part: leg") and "'legs'" in found
        shape = json.loads(d.execute_script("return JSON.stringify(window.bpcApp.shape)"))
        counts = {p["name"]: p["points"] for p in shape["parts"]}
        part = "leg" if counts.get("leg", 0) > 0 else max(counts, key=counts.get)
        print("parts:", counts, "-> editing", part)
        if part != "leg":
            d.find_element("css selector", "#part option[value=%s]" % part).click()
            wait("the override", lambda: d.find_element("id", "part-found").text.startswith("part: " + part), 30)

        # The CLI's edit with the same options: the reference for the download.
        ref = os.path.join(work, "cli-out")
        browser.run([bin_, "edit", "--quiet", "--in", chair, "--category", "chair", "--prompt", "shorter legs",
                     "--part", part, "--t-r", "4", "--seed", "3", "--steps", "8", "--upsample-steps", "4", "--models", models, "--out", ref])

        # The edit, with the CLI's options.
        d.execute_script("document.getElementById('t_r').value = '4';"
                         "document.getElementById('steps').value = '8';"
                         "document.getElementById('upsample_steps').value = '4';")
        d.find_element("id", "run").click()
        seen = set()

        def finished():
            s = d.find_element("id", "job-status")
            seen.add(s.text)
            return s.get_attribute("data-state") in ("done", "failed", "cancelled")
        wait("the edit", finished, 600)
        state = d.find_element("id", "job-status").get_attribute("data-state")
        assert state == "done", (state, d.find_element("id", "edit-error").text)
        steps = [t for t in seen if "/" in t and "eta" in t]
        print("progress lines seen: %d, e.g. %s" % (len(steps), sorted(steps)[:2]))
        assert steps, seen

        links = {a.text: a.get_attribute("href") for a in d.find_elements("css selector", "#downloads a")}
        assert "output.ply" in links and "metadata.json" in links, links
        got = urllib.request.urlopen(links["output.ply"], timeout=30).read()
        want = open(os.path.join(ref, "output.ply"), "rb").read()
        print("output.ply: served %d bytes, CLI %d bytes" % (len(got), len(want)))
        assert got == want, "the served output.ply differs from the CLI's"
        meta = json.loads(urllib.request.urlopen(links["metadata.json"], timeout=30).read())
        assert meta["prompt"] == "shorter legs" and meta["t_r"] == 4 and meta["seed"] == 3 and meta["steps"] == 8

        d.switch_to.frame(d.find_element("id", "result-view"))
        wait("the result viewer", lambda: d.execute_script("return !!(window.bpcViewer && window.bpcViewer.ready)"), 60)
        r = browser.ink(d, "canvas-0")
        assert r["inside"] > 0.01 * r["width"] * r["height"], r
        d.switch_to.default_content()

        # Another prompt on the same shape, cancelled: no output left behind.
        d.find_element("id", "prompt").clear()
        d.find_element("id", "prompt").send_keys("even shorter legs")
        wait("the part", lambda: "part: " in d.find_element("id", "part-found").text, 30)
        d.find_element("id", "run").click()
        wait("the second edit to start", lambda: d.find_element("id", "job-status").get_attribute("data-state")
             in ("running", "queued"), 30)
        d.find_element("id", "cancel").click()
        wait("the cancel", lambda: d.find_element("id", "job-status").get_attribute("data-state")
             in ("cancelled", "done"), 300)
        state = d.find_element("id", "job-status").get_attribute("data-state")
        job = json.load(urllib.request.urlopen(url + "api/job/j2", timeout=10))
        print("second edit:", state, job["state"])
        if state == "cancelled":
            left = os.listdir(os.path.join(serve_work, "jobs", "j2")) if os.path.isdir(os.path.join(serve_work, "jobs", "j2")) else []
            assert left == [], "a cancelled edit left " + repr(left)
        assert proc.poll() is None
        print("PASS")
    finally:
        if d is not None:
            d.quit()
        proc.terminate()
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)


if __name__ == "__main__":
    main()
