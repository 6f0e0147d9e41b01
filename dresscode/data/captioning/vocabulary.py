"""The words of geometric captions: each attribute value with the phrases that say it.

One table serves both directions: the offline captioner picks phrases from it (varied wording) and
the offline parser (:mod:`dresscode.assistant.parser`) reads them back. The first phrase of each
list is the canonical one. Values are those of :mod:`dresscode.garments.attributes`.
"""

from __future__ import annotations

CATEGORY = {
    "t-shirt": ["t-shirt", "tee", "tee shirt", "short top"],
    "sleeveless top": ["sleeveless top", "tank top", "sleeveless shirt"],
    "jacket": ["jacket", "open-front jacket", "cardigan jacket", "cardigan"],
    "sleeveless jacket": ["sleeveless jacket", "vest", "gilet", "waistcoat", "sleeveless cardigan"],
    "hooded jacket": ["hooded jacket", "hoodie", "hooded top", "hooded sweatshirt"],
    "dress": ["dress", "sleeved dress", "day dress"],
    "sleeveless dress": ["sleeveless dress", "tank dress", "shift dress", "sundress"],
    "dress with waistband": ["dress with waistband", "waistband dress", "belted-waist dress"],
    "jumpsuit": ["jumpsuit", "one-piece jumpsuit", "all-in-one"],
    "pants": ["pants", "trousers", "slacks"],
    "skirt": ["skirt"],
}

# Names that hold only for some attribute values: (name, category, {attribute: value or values}).
# The captioners use a name only where the garment's attributes allow it; the parser reads each as
# its category (longest phrase first: "sleeveless blouse" before "blouse").
CONTEXT_NAMES: list[tuple[str, str, dict]] = [
    ("blouse", "t-shirt", {"fit": ("regular", "loose", "wide")}),
    ("sleeveless blouse", "sleeveless top", {"fit": ("regular", "loose", "wide")}),
    ("crop top", "t-shirt", {"garment_length": "cropped"}),
    ("crop tank", "sleeveless top", {"garment_length": "cropped"}),
    ("coat", "jacket", {"garment_length": "long"}),
    ("romper", "jumpsuit", {"garment_length": "shorts"}),
    ("playsuit", "jumpsuit", {"garment_length": "shorts"}),
    ("boiler suit", "jumpsuit", {"garment_length": "ankle", "sleeve_length": ("three-quarter", "long")}),
    ("shorts", "pants", {"garment_length": "shorts"}),
    ("capris", "pants", {"garment_length": "capri"}),
    ("miniskirt", "skirt", {"garment_length": "mini"}),
    ("maxi skirt", "skirt", {"garment_length": ("maxi", "ankle")}),
]

SLEEVE = {
    "none": ["sleeveless", "no sleeves"],
    "short": ["short sleeves", "short-sleeved", "cap sleeves"],
    "elbow": ["elbow-length sleeves", "elbow sleeves", "half sleeves"],
    "three-quarter": ["three-quarter sleeves", "3/4 sleeves", "three-quarter-length sleeves"],
    "long": ["long sleeves", "long-sleeved", "full-length sleeves"],
}

LENGTH = {
    "cropped": ["cropped", "cropped length", "short-length"],
    "hip": ["hip-length", "hip length", "regular length"],
    "long": ["long-line", "tunic-length", "longline"],
    "shorts": ["shorts-length", "above-the-knee legs", "short legs"],
    "capri": ["capri-length", "calf-length legs", "three-quarter legs"],
    "mini": ["mini", "mini-length", "thigh-length"],
    "knee": ["knee-length", "knee length", "knee-high hem"],
    "midi": ["midi", "midi-length", "mid-calf length"],
    "maxi": ["maxi", "maxi-length", "long hem"],
    "ankle": ["ankle-length", "full-length", "floor-grazing"],
}

FIT = {
    "tight": ["tight", "tight-fitting", "skin-tight"],
    "fitted": ["fitted", "slim", "slim-fit"],
    "regular": ["regular fit", "straight fit", "classic fit"],
    "loose": ["loose", "relaxed", "loose-fitting"],
    "wide": ["wide", "oversized", "very wide"],
}

NECKLINE = {
    "shallow": ["shallow neckline", "high neckline", "high neck"],
    "medium": ["medium neckline", "moderate neckline", "mid-depth neckline"],
    "deep": ["deep neckline", "low-cut neckline", "deep collar"],
}

FLARE = {
    "none": ["no flare", "straight hem", "straight cut"],
    "slight": ["slightly flared", "a-line", "gently flared"],
    "flared": ["flared", "wide flare", "full flare"],
}

FLAGS = {
    "waistband": ["with waistband", "waistband", "banded waist"],
    "hood": ["with hood", "hooded", "attached hood"],
    "open_front": ["open front", "front opening", "open-front"],
}

# attribute name -> value -> phrases (the boolean flags: True -> phrases)
TABLES: dict[str, dict] = {
    "category": CATEGORY, "sleeve_length": SLEEVE, "garment_length": LENGTH, "fit": FIT,
    "neckline_depth": NECKLINE, "flare": FLARE,
}


def phrase_index() -> list[tuple[str, str, object]]:
    """(phrase, attribute, value) for every phrase, longest first (for greedy parsing)."""
    out = [(p, attr, value) for attr, table in TABLES.items() for value, phrases in table.items() for p in phrases]
    out += [(p, "category", category) for p, category, _ in CONTEXT_NAMES]
    out += [(p, flag, True) for flag, phrases in FLAGS.items() for p in phrases]
    return sorted(out, key=lambda t: -len(t[0]))
