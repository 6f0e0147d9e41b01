"""The offline parser: a caption (or a free request) read back into garment attributes.

Greedy longest-phrase matching against the captioning vocabulary, insensitive to case, hyphens
and extra spaces (the trainer's augmentation turns hyphens into spaces). What the common name
implies (a sleeveless top has no sleeves, a hooded jacket a hood) is filled in. A phrase after a
negation ("not flared", "no waistband") says the opposite where that has one value (no flare, no
flag) and nothing otherwise ("not tight" does not say which fit, "not too flared" how much).
"""

from __future__ import annotations

import re
from functools import lru_cache

from dresscode.data.captioning.offline import implied_attributes
from dresscode.data.captioning.vocabulary import phrase_index

_SPACES = re.compile(r"\s+")
_NEGATED = re.compile(r" (not|no|without|never)( a| an| too| very)?$")
_OPPOSITE = {"flare": "none", "waistband": False, "hood": False, "open_front": False}


def _norm(text: str) -> str:
    return " " + _SPACES.sub(" ", text.lower().replace("-", " ").replace(",", " , ")).strip() + " "


@lru_cache(maxsize=1)
def _phrases() -> list[tuple[str, str, object]]:
    seen, out = set(), []
    for phrase, attr, value in phrase_index():
        key = _norm(phrase)
        if key not in seen:
            seen.add(key)
            out.append((key, attr, value))
    return sorted(out, key=lambda t: -len(t[0]))


def parse_caption(text: str) -> dict:
    """Attributes stated in ``text`` (attribute -> value), implied ones included."""
    s = _norm(text)
    found: dict = {}
    for phrase, attr, value in _phrases():
        while phrase in s and attr not in found:
            at = s.index(phrase)
            negated = _NEGATED.search(s[:at])
            if negated:  # "not flared": no flare; "not too flared" or "not tight": says nothing
                if attr in _OPPOSITE and value != _OPPOSITE[attr] and negated.group(2) not in (" too", " very"):
                    found[attr] = _OPPOSITE[attr]
            else:
                found[attr] = value
            s = s[:at] + " | " + s[at + len(phrase):]  # consume it so that shorter phrases inside do not match
    if "category" in found:
        for attr, value in implied_attributes(found["category"]).items():
            found.setdefault(attr, value)
    return found
