"""Free-wording captions: the same attributes said the way a person asks for a garment.

The paper's captions ("t-shirt, short sleeves, hip length") are one register; users write sentences
("a cropped tee that stops above the waist", "relaxed cardigan with elbow sleeves"). A model trained
on the comma form alone reads the sentence form poorly (held-out category accuracy 94% on comma-form
prompts against 71% on free wording), so the offline captioner mixes in captions composed here: an optional article, adjectives
before the garment's name, clauses after it. The name comes from :data:`vocabulary.CATEGORY` or from
:data:`vocabulary.CONTEXT_NAMES` (names that hold only for some attribute values: shorts are short
pants, a romper a short-legged jumpsuit). Deterministic for a given ``random.Random``.
"""

from __future__ import annotations

import random

from dresscode.data.captioning import vocabulary as V

# attribute -> value -> (adjectives before the name, clauses after it); an empty list: no such form
SLEEVE_WORDS = {
    "none": (["sleeveless"], ["without sleeves", "with no sleeves"]),
    "short": (["short-sleeved"], ["with short sleeves", "with little sleeves"]),
    "elbow": (["elbow-sleeved"], ["with sleeves down to the elbow", "with elbow-length sleeves",
                                  "with half sleeves"]),
    "three-quarter": (["three-quarter-sleeved"], ["with three-quarter sleeves", "with 3/4 sleeves",
                                                  "with sleeves that stop below the elbow"]),
    "long": (["long-sleeved"], ["with long sleeves", "with sleeves to the wrist", "with full-length sleeves"]),
}
TOP_LENGTH_WORDS = {
    "cropped": (["cropped"], ["that stops above the waist", "cut short above the waist"]),
    "hip": (["hip-length"], ["that ends at the hips", "that covers the hips"]),
    "long": (["longline"], ["that falls past the hips", "that reaches the upper thigh"]),
}
HEM_LENGTH_WORDS = {
    "mini": (["mini", "short"], ["that ends mid-thigh", "with a hem above the knee"]),
    "knee": (["knee-length"], ["that stops at the knee", "that ends at the knee"]),
    "midi": (["midi", "mid-calf"], ["that falls to mid-calf", "that ends below the knee"]),
    "maxi": (["maxi", "floor-length"], ["that reaches the ankles", "that falls to the floor"]),
    "ankle": (["ankle-length"], ["that reaches the ankles"]),
}
LEG_LENGTH_WORDS = {
    "shorts": ([], ["with legs that stop above the knee", "with short legs"]),
    "capri": (["cropped"], ["with legs that end at the calf", "with calf-length legs"]),
    "ankle": (["full-length"], ["with full-length legs", "with legs down to the ankles"]),
    "knee": (["knee-length"], ["with legs to the knee"]),
}
FIT_WORDS = {
    "tight": (["tight-fitting", "tight", "skin-tight"], ["close to the body", "that fits tightly"]),
    "fitted": (["fitted", "slim"], ["with a slim fit", "cut close to the body"]),
    "regular": (["regular", "classic"], ["with a regular fit", "neither tight nor loose"]),
    "loose": (["loose", "relaxed", "roomy"], ["nice and loose", "with a relaxed fit"]),
    "wide": (["oversized", "boxy", "wide"], ["cut wide and oversized", "with a very loose fit"]),
}
NECK_WORDS = {
    "shallow": (["high-necked", "crew-neck"], ["with a high neck", "with a high round neckline"]),
    "medium": (["scoop-neck"], ["with a scoop neckline", "with a moderate neckline"]),
    "deep": (["deep-V", "low-cut"], ["with a deep V opening", "with a plunging neckline", "with a low neckline"]),
}
SKIRT_FLARE_WORDS = {
    "none": (["straight", "pencil"], ["with a straight skirt", "straight and not flared"]),
    "slight": (["a-line", "gently flared"], ["with a slightly flared skirt", "that flares a little"]),
    "flared": (["flared", "full-skirted"], ["with a full skirt", "with a flowing flared skirt"]),
}
HEM_FLARE_WORDS = {     # tops and skirts: the hem, not a skirt
    "none": (["straight"], ["with a straight hem", "straight and not flared"]),
    "slight": (["a-line", "gently flared"], ["that flares a little at the hem", "slightly flared"]),
    "flared": (["flared"], ["with a flared hem", "that flares out at the hem"]),
}
LEG_FLARE_WORDS = {
    "none": (["straight-leg"], ["with straight legs"]),
    "slight": (["bootcut"], ["with slightly flared legs"]),
    "flared": (["flared", "wide-leg"], ["with flared legs", "with wide flared legs"]),
}
FLAG_WORDS = {
    "waistband": (["waistbanded"], ["with a waistband", "with a separate waistband", "with a banded waist"]),
    "hood": (["hooded"], ["with a hood", "with an attached hood"]),
    "open_front": (["open-front"], ["open at the front", "that opens down the front"]),
}
OPENERS = ["", "", "a", "a", "a", "I want a", "looking for a", "make me a"]
PLURAL_NAMES = {"pants", "trousers", "slacks", "shorts", "capris"}   # "a pair of", never "a"
TOPS = {"t-shirt", "sleeveless top", "jacket", "sleeveless jacket", "hooded jacket"}
SKIRTED = {"dress", "sleeveless dress", "dress with waistband", "skirt"}


def _table(category: str, attr: str) -> dict:
    if attr == "sleeve_length":
        return SLEEVE_WORDS
    if attr == "garment_length":
        if category in TOPS:
            return TOP_LENGTH_WORDS
        return LEG_LENGTH_WORDS if category in {"pants", "jumpsuit"} else HEM_LENGTH_WORDS
    if attr == "flare":
        if category in {"pants", "jumpsuit"}:
            return LEG_FLARE_WORDS
        return SKIRT_FLARE_WORDS if category in SKIRTED - {"skirt"} else HEM_FLARE_WORDS
    return {"fit": FIT_WORDS, "neckline_depth": NECK_WORDS}[attr]


def name_options(attributes: dict) -> list[str]:
    """The names a garment of these attributes may go by: the common ones, and those its values allow."""
    category = attributes["category"]
    names = list(V.CATEGORY[category])
    for name, cat, needs in V.CONTEXT_NAMES:
        if cat == category and all(attributes.get(k) in (v if isinstance(v, tuple) else (v,)) for k, v in needs.items()):
            names.append(name)
    return names


def compose_free_caption(attributes: dict, stated: dict, rng: random.Random) -> str:
    """A sentence stating ``stated`` (attribute -> value, from ``stated_attributes``) for the garment."""
    category = attributes["category"]
    name = rng.choice(name_options(attributes))
    before, after = [], []
    for attr, value in stated.items():
        table = FLAG_WORDS if value is True else _table(category, attr)
        words = table.get(attr if value is True else value)
        if not words:
            continue
        adjectives, clauses = words          # every value has clauses; some have no adjective
        if adjectives and rng.random() < 0.4 and len(before) < 2:
            before.append(rng.choice(adjectives))
        else:
            after.append(rng.choice(clauses))
    rng.shuffle(before)
    rng.shuffle(after)
    opener = rng.choice(OPENERS)
    head = " ".join(before + [name])
    if opener:                                # every opener ends in the article "a"
        article = "a pair of" if name in PLURAL_NAMES else "an" if head[0] in "aeiou" and not head.startswith("one") else "a"
        opener = opener[:-1] + article
    text = " ".join(w for w in (opener, head) if w)
    if after:
        glue = rng.choice([", ", " "]) if len(after) == 1 else ", "
        text += glue + (", ".join(after[:-1]) + " and " + after[-1] if len(after) > 1 and rng.random() < 0.5
                        else ", ".join(after))
    return text
