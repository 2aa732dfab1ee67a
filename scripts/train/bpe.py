"""CLIP's byte-level BPE in Python, for the demo text tower.

Written from openai/CLIP clip/simple_tokenizer.py and the C++ tokenizer's
contract (include/blendedpc/text/tokenizer.hpp, src/text/tiny_clip.cpp
learn_bpe_merges), so that the ids this trainer feeds the text tower are the
ids the engine computes from the merges embedded in the exported file
(tensor `bpe_merges`). scripts/train/check_cpp.py verifies that equality with
tools/bpc-forward on the whole prompt corpus.

Scope: prompts of printable ASCII (the generator's corpus). Text cleaning is
html.unescape twice, strip, whitespace runs -> one space, lower(); no ftfy
(the C++ does not run it either).

Vocabulary of a merges list of M lines (tokenizer.hpp):
  ids 0..255     the 256 byte characters in bytes_to_unicode order
  ids 256..511   the same + "</w>"
  ids 512..      the merges, each its two halves joined, in order
  512 + M        <|startoftext|>
  513 + M        <|endoftext|>  (the largest id: CLIP pools at argmax)
"""
import html
import re

CONTEXT = 77

# CLIP's split pattern with \p{L} / \p{N} written for Python's re (exact on ASCII):
# letters [^\W\d_], a single digit \d, a run of other non-space characters.
_PAT = re.compile(r"<\|startoftext\|>|<\|endoftext\|>|'s|'t|'re|'ve|'m|'ll|'d|[^\W\d_]+|\d|(?:[^\s\w]|_)+",
                  re.IGNORECASE)


def bytes_to_unicode():
    """byte -> character, in the order that defines ids 0..255 (simple_tokenizer.py bytes_to_unicode)."""
    keep = list(range(0x21, 0x7F)) + list(range(0xA1, 0xAD)) + list(range(0xAE, 0x100))
    table = {b: chr(b) for b in keep}
    n = 0
    for b in range(256):
        if b not in table:
            table[b] = chr(0x100 + n)
            n += 1
    order = keep + [b for b in range(256) if b not in keep]
    return table, order


BYTE_TABLE, BYTE_ORDER = bytes_to_unicode()


def clean_text(s):
    s = html.unescape(html.unescape(s)).strip()
    s = re.sub(r"\s+", " ", s).strip()
    return s.lower()


def split_words(cleaned):
    return _PAT.findall(cleaned)


def word_symbols(word):
    sym = [BYTE_TABLE[b] for b in word.encode("utf-8")]
    sym[-1] += "</w>"
    return sym


def merge_pair(sym, a, b):
    """The symbols with every adjacent (a, b), left to right, joined into a + b."""
    out, i = [], 0
    while i < len(sym):
        if i + 1 < len(sym) and sym[i] == a and sym[i + 1] == b:
            out.append(a + b)
            i += 2
        else:
            out.append(sym[i])
            i += 1
    return out


def learn_merges(corpus, n_merges):
    """Greedy BPE: repeatedly merge the most frequent adjacent pair (ties: the smallest pair
    in string order, as std::map orders them in the C++ learner). Returns "a b\\n" lines."""
    words = {}
    for line in corpus:
        for w in split_words(clean_text(line)):
            if w:
                t = tuple(word_symbols(w))
                words[t] = words.get(t, 0) + 1
    out = []
    for _ in range(n_merges):
        pairs = {}
        for sym, cnt in words.items():
            for i in range(len(sym) - 1):
                k = (sym[i], sym[i + 1])
                pairs[k] = pairs.get(k, 0) + cnt
        if not pairs:
            break
        best = min(pairs.items(), key=lambda kv: (-kv[1], kv[0]))[0]
        a, b = best
        out.append(a + " " + b)
        nxt = {}
        for sym, cnt in words.items():
            t = tuple(merge_pair(sym, a, b))
            nxt[t] = nxt.get(t, 0) + cnt
        words = nxt
    return "".join(m + "\n" for m in out)


class Tokenizer:
    def __init__(self, merges_text):
        lines = [l for l in merges_text.split("\n") if l]
        if lines and lines[0].startswith("#version"):
            lines = lines[1:]
        self.merges = [tuple(l.split(" ")) for l in lines]
        self.ranks = {m: i for i, m in enumerate(self.merges)}
        vocab = [BYTE_TABLE[b] for b in BYTE_ORDER]
        vocab += [v + "</w>" for v in vocab]
        vocab += [a + b for a, b in self.merges]
        vocab += ["<|startoftext|>", "<|endoftext|>"]
        self.vocab = vocab
        self.encoder = {}
        for i, v in enumerate(vocab):
            self.encoder.setdefault(v, i)
        self.sot = len(vocab) - 2
        self.eot = len(vocab) - 1
        self.cache = {}

    @property
    def vocab_size(self):
        return len(self.vocab)

    def bpe(self, word):
        if word in self.cache:
            return self.cache[word]
        sym = word_symbols(word)
        if len(sym) == 1:
            self.cache[word] = sym
            return sym
        while len(sym) > 1:
            ranked = [(self.ranks.get((sym[i], sym[i + 1]), None), i) for i in range(len(sym) - 1)]
            ranked = [r for r in ranked if r[0] is not None]
            if not ranked:
                break
            a, b = self.merges[min(ranked)[0]]
            sym = merge_pair(sym, a, b)
        self.cache[word] = sym
        return sym

    def encode(self, text):
        ids = []
        for w in split_words(clean_text(text)):
            if w == "<|startoftext|>":
                ids.append(self.sot)
            elif w == "<|endoftext|>":
                ids.append(self.eot)
            else:
                ids += [self.encoder[p] for p in self.bpe(w)]
        return ids

    def tokenize(self, text, context=CONTEXT):
        """[SOT] + ids + [EOT], truncated keeping EOT last, zero-padded (clip.tokenize)."""
        ids = [self.sot] + self.encode(text) + [self.eot]
        if len(ids) > context:
            ids = ids[:context]
            ids[-1] = self.eot
        return ids + [0] * (context - len(ids))
