#!/usr/bin/env python3
"""Checks that the documentation matches the repository (ctest label docs).

  links    every relative link and image path in every *.md resolves to a
           file or folder of the repository (and a #fragment to a heading of the
           target .md file)
  cli      every `blendedpc <sub>` and option written in README.md and docs/cli.md
           exists in `blendedpc <sub> --help`, and every option of every
           `--help` is documented in docs/cli.md (in the subcommand's section, or
           in its "Global options" section)
  history  no document, comment or file name speaks of the history of the work
           (work dates, numbered sittings, issue numbers; the word list is
           HISTORY below)
  images   every image under docs/ is referenced by some *.md

The repository's files are `git ls-files` plus untracked files git does not
ignore (a new page counts before it is added).

Usage: check_docs.py --source DIR [--blendedpc EXE] [--check NAME ...]
Every failure is printed as FILE:LINE: what is wrong; the exit status is 1 if
any, 77 (skipped) when only the cli check was asked for and EXE is missing.
Only the Python standard library is used.
"""
import argparse
import ast
import io
import os
import re
import subprocess
import sys
import tokenize

IMAGE_EXT = (".png", ".jpg", ".jpeg", ".gif", ".svg", ".webp")

# Words that speak of how or when the project was made. Dates are allowed in
# table rows only (a measurement names its machine and date there).
HISTORY = [
    (re.compile(r"\bsessions?[ _-]?\d+", re.I), "names a numbered work session"),
    (re.compile(r"\bissues?\s*#?\d+", re.I), "cites an issue number"),
    (re.compile(r"\b(?:the|its|this|that)\s+issue(?:'s)?\b", re.I), "refers to a work issue"),
    (re.compile(r"\breview of git diff\b", re.I), "refers to a code review"),
    (re.compile(r"\b(?:sprint|work period|sitting)\s*\d+", re.I), "names a numbered work period"),
]
DATE = re.compile(r"\b20\d\d-[01]\d-[0-3]\d\b")
HISTORY_NAME = re.compile(r"(?:session|issue|sprint)[ _-]?\d+|20\d\d-[01]\d-[0-3]\d", re.I)

SOURCE_EXT = (".cpp", ".hpp", ".h", ".cc", ".py", ".sh", ".cmake", ".sbatch")


class Report:
    def __init__(self):
        self.errors = []

    def add(self, path, line, msg):
        self.errors.append(f"{path}:{line}: {msg}" if line else f"{path}: {msg}")


def tracked_files(root):
    try:
        out = subprocess.run(["git", "-C", root, "ls-files", "-z", "--cached", "--others", "--exclude-standard"], capture_output=True, check=True).stdout
        files = [f for f in out.decode().split("\0") if f]
        if files:
            return sorted(f for f in files if os.path.exists(os.path.join(root, f)))
    except (OSError, subprocess.CalledProcessError):
        pass
    files = []
    for d, dirs, names in os.walk(root):
        dirs[:] = [x for x in dirs if not x.startswith(".") and not x.startswith("build")]
        for n in names:
            files.append(os.path.relpath(os.path.join(d, n), root))
    return sorted(files)


def read_text(root, rel):
    with open(os.path.join(root, rel), encoding="utf-8", errors="replace") as f:
        return f.read()


# ---------------------------------------------------------------- markdown

FENCE = re.compile(r"^\s*(```|~~~)")
INLINE_CODE = re.compile(r"(`+)(.+?)\1")
LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
IMG_TAG = re.compile(r"<img\b[^>]*\bsrc=\"([^\"]+)\"", re.I)


def md_lines(text):
    """(line number, text, in_code_block) for every line of a markdown file."""
    in_code = False
    for i, line in enumerate(text.splitlines(), 1):
        if FENCE.match(line):
            yield i, line, True
            in_code = not in_code
            continue
        yield i, line, in_code


def slug(heading):
    """GitHub's anchor of a heading."""
    s = heading.strip().lower()
    s = re.sub(r"`", "", s)
    s = re.sub(r"[^\w\- ]", "", s)
    return s.replace(" ", "-")


def anchors(text):
    seen = {}
    out = set()
    for _, line, code in md_lines(text):
        m = re.match(r"^#{1,6}\s+(.*?)\s*#*\s*$", line)
        if m and not code:
            s = slug(m.group(1))
            n = seen.get(s, 0)
            out.add(s if n == 0 else f"{s}-{n}")
            seen[s] = n + 1
    return out


def check_links(root, files, rep):
    fileset = set(files)
    dirs = {os.path.dirname(f) for f in files}
    for d in list(dirs):
        while d:
            d = os.path.dirname(d)
            dirs.add(d)
    refs = set()
    for md in (f for f in files if f.endswith(".md")):
        text = read_text(root, md)
        for n, line, code in md_lines(text):
            if code:
                continue
            plain = INLINE_CODE.sub("", line)
            for target in LINK.findall(plain) + IMG_TAG.findall(plain):
                if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.I):  # http:, https:, mailto:
                    continue
                path, _, frag = target.partition("#")
                if not path:
                    dest = md
                else:
                    if path.startswith("/"):
                        rep.add(md, n, f"link '{target}' is absolute; use a path relative to {md}")
                        continue
                    dest = os.path.normpath(os.path.join(os.path.dirname(md), path))
                    if dest.startswith(".."):
                        rep.add(md, n, f"link '{target}' points outside the repository")
                        continue
                    if dest not in fileset and dest.rstrip("/") not in dirs:
                        rep.add(md, n, f"link '{target}' does not resolve to a file of the repository ({dest})")
                        continue
                refs.add(dest)
                if frag and dest.endswith(".md") and dest in fileset:
                    if frag.lower() not in anchors(read_text(root, dest)):
                        rep.add(md, n, f"link '{target}': {dest} has no heading with anchor #{frag}")
    return refs


def check_images(root, files, rep):
    refs = check_links(root, files, Report())
    for f in files:
        if f.startswith("docs/") and f.lower().endswith(IMAGE_EXT) and f not in refs:
            rep.add(f, 0, "image is referenced by no *.md file (reference it or delete it)")


# ---------------------------------------------------------------- CLI


def help_text(exe, args):
    r = subprocess.run([exe] + args + ["--help"], capture_output=True, text=True, timeout=60)
    return r.stdout + r.stderr


def parse_help(text):
    """(subcommands, options) of one CLI11 help text."""
    subs, opts = [], set()
    section = ""
    for line in text.splitlines():
        if re.match(r"^\S.*:\s*$", line):
            section = line.strip().rstrip(":").lower()
            continue
        m = re.match(r"^\s+(\S+)", line)
        if not m:
            continue
        first = m.group(1)
        if section.startswith("subcommand"):
            subs.append(first)
        elif first.startswith("-"):
            for name in first.split(","):
                if name.startswith("--"):
                    opts.add(name.split("=")[0])
    return subs, opts


OPT = re.compile(r"(?<![\w-])--[a-z0-9][a-z0-9-]*")
CMD = re.compile(r"(?:^|[\s/`(|;])blendedpc\s+([a-z][a-z0-9-]*)")


def cli_mentions(root, md):
    """(line, subcommand, options) for each blendedpc command written in code in md."""
    out = []
    text = read_text(root, md)
    cont = None  # the subcommand of a code-block command that goes on on the next line
    for n, line, code in md_lines(text):
        if code:
            if FENCE.match(line):
                cont = None
                continue
            m = CMD.search(line)
            if m:
                out.append((n, m.group(1), OPT.findall(line[m.end():])))
                cont = m.group(1)
            elif cont and line[:1].isspace() and line.strip():
                out.append((n, cont, OPT.findall(line)))
            else:
                cont = None
        else:
            for _, span in INLINE_CODE.findall(line):
                m = CMD.search(" " + span)
                if m:
                    out.append((n, m.group(1), OPT.findall(span[m.end() - 1:])))
    return out


def cli_sections(root, md):
    """{section: {option: line}} of docs/cli.md; section = subcommand or 'global'."""
    sections = {}
    cur = None
    for n, line, code in md_lines(read_text(root, md)):
        m = re.match(r"^#{2,3}\s+(.*)$", line)
        if m and not code:
            title = m.group(1).strip().strip("`")
            mm = re.match(r"^blendedpc\s+([a-z][a-z0-9-]*)", title)
            if mm:
                cur = mm.group(1)
            elif title.lower().startswith("global"):
                cur = "global"
            else:
                cur = None
            if cur:
                sections.setdefault(cur, {})
            continue
        if cur:
            for o in OPT.findall(line):
                sections[cur].setdefault(o, n)
    return sections


def check_cli(root, files, exe, rep):
    if not exe or not os.access(exe, os.X_OK):
        print(f"check_docs: cli check skipped: no blendedpc executable ({exe})")
        return "skipped"
    subs, global_opts = parse_help(help_text(exe, []))
    global_opts.discard("--help")
    if not subs:
        rep.add(exe, 0, "`blendedpc --help` lists no subcommands (help format not understood)")
        return
    sub_opts = {}
    for s in subs:
        _, o = parse_help(help_text(exe, [s]))
        o.discard("--help")
        sub_opts[s] = o
    cli_md = "docs/cli.md"
    if cli_md not in files:
        rep.add(cli_md, 0, "missing: the CLI reference every --help option must be documented in")
        return
    for md in ("README.md", cli_md):
        if md not in files:
            continue
        for n, sub, opts in cli_mentions(root, md):
            if sub not in sub_opts:
                rep.add(md, n, f"'blendedpc {sub}' is not a subcommand (blendedpc --help lists: {', '.join(subs)})")
                continue
            for o in opts:
                if o not in sub_opts[sub] and o not in global_opts and o != "--help":
                    rep.add(md, n, f"'blendedpc {sub} {o}': no such option in `blendedpc {sub} --help`")
    sections = cli_sections(root, cli_md)
    for sec, opts in sections.items():
        if sec == "global":
            known = global_opts
        elif sec in sub_opts:
            known = sub_opts[sec] | global_opts
        else:
            rep.add(cli_md, min(opts.values(), default=0), f"section 'blendedpc {sec}': no such subcommand")
            continue
        for o, n in opts.items():
            if o not in known and o != "--help":
                rep.add(cli_md, n, f"section 'blendedpc {sec}' documents {o}, which `blendedpc {sec} --help` lacks")
    glob = set(sections.get("global", {}))
    for o in sorted(global_opts - glob):
        rep.add(cli_md, 0, f"global option {o} (in `blendedpc --help`) is not documented under a 'Global options' heading")
    for s in subs:
        if s not in sections:
            rep.add(cli_md, 0, f"subcommand '{s}' (in `blendedpc --help`) has no '## blendedpc {s}' section")
            continue
        for o in sorted(sub_opts[s] - set(sections[s]) - global_opts):
            rep.add(cli_md, 0, f"'blendedpc {s} {o}' (in `blendedpc {s} --help`) is not documented in section 'blendedpc {s}'")


# ---------------------------------------------------------------- history


def c_comments(text):
    """(line, text) of every // and /* */ comment of C/C++ source."""
    out = []
    i, n, line = 0, len(text), 1
    while i < n:
        c = text[i]
        if c == "\n":
            line += 1
            i += 1
        elif text.startswith("//", i):
            j = text.find("\n", i)
            j = n if j < 0 else j
            out.append((line, text[i:j]))
            i = j
        elif text.startswith("/*", i):
            j = text.find("*/", i + 2)
            j = n if j < 0 else j + 2
            for k, part in enumerate(text[i:j].split("\n")):
                out.append((line + k, part))
            line += text.count("\n", i, j)
            i = j
        elif text.startswith('R"', i) and (i == 0 or not (text[i - 1].isalnum() or text[i - 1] == "_")):
            m = re.match(r'R"([^(\s]*)\(', text[i:])
            if not m:
                i += 1
                continue
            end = text.find(")" + m.group(1) + '"', i)
            end = n if end < 0 else end + len(m.group(1)) + 2
            line += text.count("\n", i, end)
            i = end
        elif c in "\"'":
            if c == "'" and i > 0 and text[i - 1].isalnum():  # digit separator 1'000
                i += 1
                continue
            j = i + 1
            while j < n and text[j] != c and text[j] != "\n":
                j += 2 if text[j] == "\\" else 1
            i = j + 1
        else:
            i += 1
    return out


def py_comments(text):
    out = []
    try:
        for tok in tokenize.generate_tokens(io.StringIO(text).readline):
            if tok.type == tokenize.COMMENT:
                out.append((tok.start[0], tok.string))
        tree = ast.parse(text)
    except (tokenize.TokenError, SyntaxError, IndentationError):
        return [(i, l) for i, l in enumerate(text.splitlines(), 1)]
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(getattr(first, "value", None), ast.Constant) \
                    and isinstance(first.value.value, str):
                for k, part in enumerate(first.value.value.split("\n")):
                    out.append((first.lineno + k, part))
    return out


def hash_comments(text):
    """# comments of shell / CMake (a # at line start or after whitespace, outside quotes)."""
    out = []
    for i, line in enumerate(text.splitlines(), 1):
        if line.startswith("#!"):
            continue
        stripped = re.sub(r"\"(?:[^\"\\]|\\.)*\"|'[^']*'", "", line)
        m = re.search(r"(?:^|\s)#", stripped)
        if m:
            out.append((i, stripped[m.start():]))
    return out


def comments_of(root, rel):
    text = read_text(root, rel)
    base = os.path.basename(rel)
    if rel.endswith((".cpp", ".hpp", ".h", ".cc")):
        return c_comments(text)
    if rel.endswith(".py"):
        return py_comments(text)
    if rel.endswith((".sh", ".cmake", ".sbatch")) or base == "CMakeLists.txt" or rel == ".ci/run" \
            or text.startswith("#!/usr/bin/env bash") or text.startswith("#!/bin/"):
        return hash_comments(text)
    return []


def history_hits(line):
    hits = list(dict.fromkeys(why for rx, why in HISTORY if rx.search(line)))
    if DATE.search(line) and not line.lstrip().startswith("|"):
        hits.append("names a date outside a measurement table")
    return hits


def check_history(root, files, rep, self_path):
    for f in files:
        if HISTORY_NAME.search(os.path.basename(f)):
            rep.add(f, 0, "file name refers to the history of the work")
        if os.path.abspath(os.path.join(root, f)) == self_path:
            continue
        if f.endswith(".md"):
            lines = enumerate(read_text(root, f).splitlines(), 1)
            kind = "document"
        elif f.endswith(SOURCE_EXT) or os.path.basename(f) == "CMakeLists.txt" or f == ".ci/run":
            lines = comments_of(root, f)
            kind = "comment"
        else:
            continue
        for n, line in lines:
            for why in history_hits(line):
                rep.add(f, n, f"{kind} {why}: {line.strip()[:120]}")


# ---------------------------------------------------------------- main


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--source", required=True, help="repository root")
    ap.add_argument("--blendedpc", help="the blendedpc executable (for the cli check)")
    ap.add_argument("--check", action="append", choices=["links", "cli", "history", "images"],
                    help="run only these checks (default: all)")
    a = ap.parse_args()
    root = os.path.abspath(a.source)
    files = tracked_files(root)
    checks = a.check or ["links", "cli", "history", "images"]
    rep = Report()
    if "links" in checks:
        check_links(root, files, rep)
    skipped = False
    if "cli" in checks:
        skipped = check_cli(root, files, a.blendedpc, rep) == "skipped"
    if "history" in checks:
        check_history(root, files, rep, os.path.abspath(__file__))
    if "images" in checks:
        check_images(root, files, rep)
    for e in rep.errors:
        print(e)
    if rep.errors:
        print(f"check_docs ({', '.join(checks)}): {len(rep.errors)} problem(s)", file=sys.stderr)
        return 1
    if skipped and checks == ["cli"]:
        return 77
    print(f"check_docs ({', '.join(checks)}): {len(files)} files, no problems")
    return 0


if __name__ == "__main__":
    sys.exit(main())
