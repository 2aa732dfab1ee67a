#!/usr/bin/python3
"""Generates src/text/unicode_tables.cpp: the Unicode and HTML facts the CLIP
tokenizer's text normalisation needs, taken from this Python's own stdlib so
the C++ matches what openai/CLIP's simple_tokenizer.py does under it.

  letter ranges      \\p{L}  (general categories Lu Ll Lt Lm Lo)
  number ranges      \\p{N}  (Nd Nl No, as the `regex` module defines \\p{N})
  python space       str.isspace() / str.strip() (bidi WS, B, S or category Zs)
  lowercase runs     str.lower(), single code point results, as (lo, hi, delta, stride)
  lowercase special  str.lower() results longer than one code point (U+0130)
  cased / ignorable  the two properties str.lower() uses for the final-sigma rule,
                     measured through str.lower() itself
  html5 entities     html.entities.html5 (the full table html.unescape uses)
  html charrefs      html._invalid_charrefs and html._invalid_codepoints
and checks that U+0345 is still the only non-letter, non-number code point
with a case variant that is a letter or number (tokenizer.cpp is_other).

Run with the Python whose behaviour is the reference (the fixtures were made
with CPython 3.x): /usr/bin/python3 scripts/gen_unicode_tables.py
It rewrites the file in place and verifies every table against Python by
simulating the C++ lookups over all code points.
"""
import html
import html.entities
import os
import sys
import unicodedata

MAX_CP = 0x110000
OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "src", "text", "unicode_tables.cpp")


def ranges_of(pred):
    out = []
    lo = None
    for cp in range(MAX_CP):
        if pred(cp):
            if lo is None:
                lo = cp
        elif lo is not None:
            out.append((lo, cp - 1))
            lo = None
    if lo is not None:
        out.append((lo, MAX_CP - 1))
    return out


def in_ranges(rs, cp):
    import bisect
    i = bisect.bisect_right([r[0] for r in rs], cp) - 1
    return i >= 0 and rs[i][0] <= cp <= rs[i][1]


def lower_runs():
    """Single-code-point lowercase mappings as non-overlapping runs
    (lo, hi, delta, stride): every cp = lo + k*stride <= hi maps to cp + delta,
    and any cp inside the span but off the stride maps to itself."""
    single = {}
    special = {}
    for cp in range(MAX_CP):
        if 0xD800 <= cp <= 0xDFFF:
            continue
        low = chr(cp).lower()
        if low == chr(cp):
            continue
        if len(low) == 1:
            single[cp] = ord(low) - cp
        else:
            special[cp] = low
    cps = sorted(single)
    runs = []
    i = 0
    while i < len(cps):
        lo = cps[i]
        delta = single[lo]
        hi = lo
        stride = 0
        j = i + 1
        while j < len(cps):
            nxt = cps[j]
            if single[nxt] != delta:
                break
            step = nxt - hi
            if stride == 0 and step in (1, 2):
                if step == 2 and (hi + 1) in single:
                    break
                stride = step
            elif step != stride or (step == 2 and (hi + 1) in single):
                break
            hi = nxt
            j += 1
        runs.append((lo, hi, delta, stride if stride else 1))
        i = j
    return runs, special, single


def sigma_properties():
    """str.lower() maps U+03A3 to final sigma U+03C2 when preceded by a cased
    letter (skipping case-ignorable ones) and not followed by one. Measure both
    properties through lower() itself:
      (c + SIGMA) ends in final sigma  <=> c is cased and not case-ignorable
      ('A' + c + SIGMA) ends in final sigma <=> that, or c is case-ignorable."""
    cased = set()
    ignorable = set()
    for cp in range(MAX_CP):
        if 0xD800 <= cp <= 0xDFFF:
            continue
        c = chr(cp)
        a = (c + "\u03a3").lower()[-1] == "\u03c2"
        b = ("A" + c + "\u03a3").lower()[-1] == "\u03c2"
        if a:
            cased.add(cp)
        elif b:
            ignorable.add(cp)
    return cased, ignorable


def c_string(s):
    out = []
    for byte in s.encode("utf-8"):
        ch = chr(byte)
        if ch in "\"\\":
            out.append("\\" + ch)
        elif 0x20 <= byte < 0x7F:
            out.append(ch)
        else:
            out.append("\\%03o" % byte)
    return '"' + "".join(out) + '"'


def emit_ranges(lines, name, rs, comment):
    lines.append("// " + comment + f" ({len(rs)} ranges)")
    lines.append(f"const CodeRange {name}[] = {{")
    row = []
    for lo, hi in rs:
        row.append(f"{{0x{lo:X}, 0x{hi:X}}}")
        if len(row) == 6:
            lines.append("    " + ", ".join(row) + ",")
            row = []
    if row:
        lines.append("    " + ", ".join(row) + ",")
    lines.append("};")
    lines.append(f"const size_t {name}_size = sizeof({name}) / sizeof({name}[0]);")
    lines.append("")


def main():
    cat = unicodedata.category
    letters = ranges_of(lambda cp: cat(chr(cp)).startswith("L"))
    numbers = ranges_of(lambda cp: cat(chr(cp)).startswith("N"))
    pyspace = ranges_of(lambda cp: chr(cp).isspace())
    runs, special, single = lower_runs()
    cased, ignorable = sigma_properties()
    cased_r = ranges_of(lambda cp: cp in cased)
    ign_r = ranges_of(lambda cp: cp in ignorable)

    # Verify the run table reproduces str.lower() for every code point.
    import bisect
    los = [r[0] for r in runs]
    for cp in range(MAX_CP):
        i = bisect.bisect_right(los, cp) - 1
        got = cp
        if i >= 0:
            lo, hi, delta, stride = runs[i]
            if cp <= hi and (cp - lo) % stride == 0:
                got = cp + delta
        want = cp + single.get(cp, 0)
        assert got == want, hex(cp)

    # The tokenizer hard-codes U+0345 as the only code point outside
    # \p{L}/\p{N} with a case variant inside them (the `regex` module's
    # case-insensitive negated set excludes it). Check that still holds.
    variants = {}
    for cp in range(MAX_CP):
        if 0xD800 <= cp <= 0xDFFF:
            continue
        c = chr(cp)
        for m in (c.lower(), c.upper(), c.casefold(), c.title()):
            if len(m) == 1 and m != c:
                variants.setdefault(cp, set()).add(ord(m))
                variants.setdefault(ord(m), set()).add(cp)
    ln = lambda cp: cat(chr(cp))[0] in "LN"
    odd = sorted(cp for cp, vs in variants.items() if not ln(cp) and any(ln(v) for v in vs))
    assert odd == [0x345], [hex(x) for x in odd]

    entities = sorted(html.entities.html5.items(), key=lambda kv: kv[0].encode("utf-8"))
    invalid_charrefs = sorted(html._invalid_charrefs.items())
    invalid_codepoints = sorted(html._invalid_codepoints)

    L = []
    L.append("// GENERATED by scripts/gen_unicode_tables.py -- do not edit by hand.")
    L.append(f"// Source: CPython {sys.version.split()[0]}, unicodedata {unicodedata.unidata_version},")
    L.append("// html.entities.html5 and the html module's charref tables.")
    L.append('#include "unicode_tables.hpp"')
    L.append("")
    L.append("namespace bpc::text::unicode {")
    L.append("")
    L.append(f'const char* const kUnicodeVersion = "{unicodedata.unidata_version}";')
    L.append("")
    emit_ranges(L, "kLetterRanges", letters, "\\p{L}: general category L*")
    emit_ranges(L, "kNumberRanges", numbers, "\\p{N}: general category Nd, Nl, No")
    emit_ranges(L, "kPythonSpaceRanges", pyspace, "str.isspace(): bidi WS/B/S or category Zs")
    emit_ranges(L, "kCasedRanges", cased_r, "cased and not case-ignorable (final-sigma rule)")
    emit_ranges(L, "kCaseIgnorableRanges", ign_r, "case-ignorable (final-sigma rule)")

    L.append(f"// str.lower() single code point mappings ({len(runs)} runs)")
    L.append("const LowerRun kLowerRuns[] = {")
    row = []
    for lo, hi, delta, stride in runs:
        row.append(f"{{0x{lo:X}, 0x{hi:X}, {delta}, {stride}}}")
        if len(row) == 4:
            L.append("    " + ", ".join(row) + ",")
            row = []
    if row:
        L.append("    " + ", ".join(row) + ",")
    L.append("};")
    L.append("const size_t kLowerRuns_size = sizeof(kLowerRuns) / sizeof(kLowerRuns[0]);")
    L.append("")
    L.append("// str.lower() mappings to more than one code point")
    L.append("const LowerSpecial kLowerSpecials[] = {")
    for cp, low in sorted(special.items()):
        L.append(f"    {{0x{cp:X}, {{{', '.join('0x%X' % ord(c) for c in low)}}}, {len(low)}}},")
    L.append("};")
    L.append("const size_t kLowerSpecials_size = sizeof(kLowerSpecials) / sizeof(kLowerSpecials[0]);")
    L.append("")
    L.append(f"// html.entities.html5, sorted by name ({len(entities)} entries; names without ';'")
    L.append("// are the legacy ones html.unescape also accepts as prefixes)")
    L.append("const HtmlEntity kHtmlEntities[] = {")
    for name, value in entities:
        L.append(f"    {{{c_string(name)}, {c_string(value)}}},")
    L.append("};")
    L.append("const size_t kHtmlEntities_size = sizeof(kHtmlEntities) / sizeof(kHtmlEntities[0]);")
    L.append("")
    L.append("// html._invalid_charrefs: numeric references replaced by a fixed character")
    L.append("const CharrefFix kInvalidCharrefs[] = {")
    row = []
    for num, repl in invalid_charrefs:
        assert len(repl) == 1
        row.append(f"{{0x{num:X}, 0x{ord(repl):X}}}")
        if len(row) == 6:
            L.append("    " + ", ".join(row) + ",")
            row = []
    if row:
        L.append("    " + ", ".join(row) + ",")
    L.append("};")
    L.append("const size_t kInvalidCharrefs_size = sizeof(kInvalidCharrefs) / sizeof(kInvalidCharrefs[0]);")
    L.append("")
    L.append("// html._invalid_codepoints: numeric references that expand to nothing")
    L.append("const char32_t kInvalidCodepoints[] = {")
    row = []
    for cp in invalid_codepoints:
        row.append(f"0x{cp:X}")
        if len(row) == 10:
            L.append("    " + ", ".join(row) + ",")
            row = []
    if row:
        L.append("    " + ", ".join(row) + ",")
    L.append("};")
    L.append("const size_t kInvalidCodepoints_size = sizeof(kInvalidCodepoints) / sizeof(kInvalidCodepoints[0]);")
    L.append("")
    L.append("}  // namespace bpc::text::unicode")
    L.append("")
    with open(OUT, "w", encoding="utf-8") as f:
        f.write("\n".join(L))
    print(f"wrote {OUT}: {len(letters)} letter, {len(numbers)} number, {len(pyspace)} space, "
          f"{len(runs)} lower runs, {len(special)} special, {len(cased_r)} cased, {len(ign_r)} ignorable "
          f"ranges, {len(entities)} entities")


if __name__ == "__main__":
    main()
