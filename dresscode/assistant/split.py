"""The offline prompt splitter: one garment request -> a shape prompt and a texture prompt.

    split_prompt("a knee-length skirt with a waistband in red gingham cotton")
    -> Split(shape="a knee-length skirt with a waistband", texture="red gingham cotton")

SewingGPT reads only the shape (its captions never name colour or material); the texture model reads
only the fabric. Texture words are the colour, material and print words the captioner keeps out of
captions (``dresscode.data.captioning.base.FORBIDDEN_WORDS``) plus the texture library's family words.
Each run of them ("red gingham cotton", "navy and white striped") goes to the texture prompt, with
the preposition that introduced it ("in", "made of", "of", "from") and an article after it dropped
from the shape; one unknown word between such a preposition and the run is the fabric's too ("in
heather grey jersey": "heather grey jersey"). A request that names no fabric gets a plain default
for its garment (jeans are denim).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from dresscode.data.captioning.base import FORBIDDEN_WORDS

__all__ = ["DEFAULT_TEXTURE", "Split", "split_prompt"]

DEFAULT_TEXTURE = "white cotton"
# garments whose name says their fabric
IMPLIED_TEXTURE = {"jeans": ("blue", "denim")}
MATERIALS = {"cotton", "denim", "silk", "satin", "wool", "woolen", "woollen", "linen", "leather", "suede", "velvet",
             "corduroy", "polyester", "nylon", "lace", "knit", "knitted", "jersey", "chiffon", "tweed", "fleece",
             "cashmere", "spandex", "lycra", "twill", "canvas", "poplin", "flannel", "chino", "chambray", "organza",
             "tulle", "georgette", "crepe", "muslin", "gauze", "seersucker", "terry", "sateen", "mohair", "alpaca"}
# family words of the texture library that the captioner's list lacks, and words that join texture words
TEXTURE_WORDS = FORBIDDEN_WORDS | MATERIALS | {"check", "checks", "tartan", "herringbone", "houndstooth", "dogstooth", "twill",
                                   "chino", "canvas", "poplin", "rib", "ribbed", "flannel", "dots", "dot",
                                   "spotted", "breton", "flower", "flowers", "light", "dark", "pale", "bright",
                                   "forest", "mustard", "charcoal", "stripe", "striped", "wash", "washed"}
JOINERS = {"and", "&", "with", "on"}
# tone words are texture words only next to a colour or material ("light blue", not "a light jacket")
TONES = {"light", "dark", "pale", "bright", "forest", "mustard"}
LEADS = ("made of", "in", "of", "from", "with")
FABRIC_LEADS = ("made of", "in", "of", "from")  # leads after which one unknown word still names the fabric
ARTICLES = {"a", "an", "the"}
_TOKEN = re.compile(r"[A-Za-z0-9]+(?:['-][A-Za-z0-9]+)*|[^\sA-Za-z0-9]")


@dataclass(frozen=True)
class Split:
    """What SewingGPT draws (``shape``) and what the texture model paints (``texture``)."""

    shape: str
    texture: str
    texture_given: bool  # False: the request named no fabric and ``texture`` is the default


def _texture_word(tokens: list[str], i: int) -> bool:
    word = tokens[i].lower()
    if word in TONES:
        return i + 1 < len(tokens) and tokens[i + 1].lower() in TEXTURE_WORDS - TONES
    return word in TEXTURE_WORDS


def _runs(tokens: list[str]) -> list[tuple[int, int]]:
    """[start, end) spans of texture words, joined across "and"/"with" between two texture words."""
    runs: list[tuple[int, int]] = []
    i = 0
    while i < len(tokens):
        if not _texture_word(tokens, i):
            i += 1
            continue
        j = i + 1
        while j < len(tokens):
            if _texture_word(tokens, j):
                j += 1
            elif tokens[j].lower() in JOINERS and j + 1 < len(tokens) and _texture_word(tokens, j + 1):
                j += 2
            else:
                break
        runs.append((i, j))
        i = j
    return runs


def _lead(tokens: list[str], start: int, leads: tuple[str, ...] = LEADS) -> int:
    """Where the preposition introducing a texture run starts (``start`` when there is none)."""
    before = [t.lower() for t in tokens[:start]]
    for lead in leads:
        words = lead.split()
        if before[-len(words):] == words:
            return start - len(words)
    return start


def _span(tokens: list[str], start: int) -> tuple[int, int]:
    """(where the shape loses words, where the texture words begin) of the texture run at ``start``: the
    run's preposition and an article after it go; one unknown word after a fabric preposition joins the
    texture ("in heather grey": "heather grey")."""
    for gap, leads in ((0, LEADS), (1, FABRIC_LEADS)):
        first = start - gap
        if first < 0 or any(not t[0].isalnum() or t.lower() in ARTICLES for t in tokens[first:start]):
            break
        k = first - 1 if first > 0 and tokens[first - 1].lower() in ARTICLES else first
        lead = _lead(tokens, k, leads)
        if lead < k:
            return lead, first
    return start, start


def _join(tokens: list[str]) -> str:
    text = " ".join(tokens)
    text = re.sub(r"\s+([,.;:!?)])", r"\1", text)
    text = re.sub(r"([(])\s+", r"\1", text)
    text = re.sub(r"(^|,)\s*,", r"\1", text)  # a comma left alone where a texture run was
    return text.strip(" ,;:")


def split_prompt(prompt: str) -> Split:
    """The shape and texture prompts of one garment request (see the module doc)."""
    tokens = _TOKEN.findall(prompt)
    spans = [(*_span(tokens, a), b) for a, b in _runs(tokens)]
    texture = " ".join(" ".join(tokens[first:b]) for _, first, b in spans)
    keep = [True] * len(tokens)
    for cut, _, b in spans:
        for k in range(cut, b):
            keep[k] = False
    shape = _join([t for t, k in zip(tokens, keep) if k])
    shape = re.sub(r"\b(a|an|the)\s*$", "", shape).strip(" ,") or shape
    if not shape:
        shape = prompt.strip()
    implied = next((t for word, t in IMPLIED_TEXTURE.items() if re.search(rf"\b{word}\b", shape.lower())), None)
    if texture:
        if implied and not MATERIALS & set(texture.lower().split()):  # "blue jeans": blue denim
            texture = f"{texture} {implied[1]}"
        return Split(shape=shape, texture=texture, texture_given=True)
    return Split(shape=shape, texture=" ".join(implied) if implied else DEFAULT_TEXTURE, texture_given=False)
