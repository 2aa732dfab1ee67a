#!/usr/bin/python3
"""Summarises a ctest JUnit file: counts, and why tests were skipped.

Usage: test-summary.py JUNIT.xml
Skip reasons are read from each skipped test's output (GTEST_SKIP messages,
"note:"/"skip:" lines of the script tests) and grouped: no fixtures, no real
data, no Chromium, no clang, no PCL, other.
"""
import collections
import re
import sys
import xml.etree.ElementTree as ET

GROUPS = [
    ("no fixtures (BLENDEDPC_FIXTURES)", re.compile(r"fixture", re.I)),
    ("no real data (BLENDEDPC_REALDATA)", re.compile(r"realdata|real data|real-data", re.I)),
    ("no Chromium", re.compile(r"chrom", re.I)),
    ("no clang/libFuzzer", re.compile(r"clang|libfuzzer", re.I)),
    ("no PCL", re.compile(r"\bpcl\b", re.I)),
    ("no Slurm", re.compile(r"slurm", re.I)),
    ("a kernel path this CPU lacks (AVX-512, bf16)", re.compile(r"avx-?512|bf16", re.I)),
]


def reason(text):
    for name, rx in GROUPS:
        if rx.search(text or ""):
            return name
    return "other"


def main():
    root = ET.parse(sys.argv[1]).getroot()
    cases = root.iter("testcase")
    counts = collections.Counter()
    why = collections.Counter()
    examples = {}
    for c in cases:
        status = c.get("status", "")
        skipped = c.find("skipped") is not None or status in ("notrun", "disabled")
        out = (c.findtext("system-out") or "") + (c.findtext("skipped") or "")
        sk = c.find("skipped")
        if sk is not None:
            out += " " + (sk.get("message") or "")
        if skipped:
            counts["skipped"] += 1
            r = reason(out)
            why[r] += 1
            examples.setdefault(r, c.get("name"))
        elif c.find("failure") is not None or status == "fail":
            counts["failed"] += 1
        else:
            counts["passed"] += 1
    print("summary: %d passed, %d failed, %d skipped" % (counts["passed"], counts["failed"], counts["skipped"]))
    for r, n in why.most_common():
        print("  skipped %4d: %s (e.g. %s)" % (n, r, examples[r]))


if __name__ == "__main__":
    main()
