"""The offline prompt splitter: shape words to SewingGPT, fabric words to the texture model."""

from __future__ import annotations

import pytest

from dresscode.assistant.split import DEFAULT_TEXTURE, split_prompt
from dresscode.data.captioning.base import forbidden_words


@pytest.mark.parametrize(("prompt", "shape", "texture"), [
    ("a knee-length skirt with a waistband in red gingham cotton", "a knee-length skirt with a waistband",
     "red gingham cotton"),
    ("navy denim jacket, hip length", "jacket, hip length", "navy denim"),
    ("a floor-length dress made of light blue satin", "a floor-length dress", "light blue satin"),
    ("t-shirt, short sleeves, navy and white striped jersey", "t-shirt, short sleeves", "navy and white striped jersey"),
    ("a light jacket in dark green wool", "a light jacket", "dark green wool"),
    ("a sleeveless top with red polka dots on white", "a sleeveless top", "red polka dots on white"),
    ("blue jeans", "jeans", "blue denim"),
    # an article after the preposition, and one word the lists lack, stay with the fabric
    ("t-shirt, regular fit, in heather grey cotton jersey", "t-shirt, regular fit", "heather grey cotton jersey"),
    ("sleeveless dress, midi, in a floral print linen", "sleeveless dress, midi", "floral print linen"),
    ("a dress with a floral print", "a dress", "floral print"),
    ("a t-shirt with long sleeves in red", "a t-shirt with long sleeves", "red"),
])
def test_a_request_splits_into_shape_and_fabric(prompt, shape, texture):
    split = split_prompt(prompt)
    assert (split.shape, split.texture, split.texture_given) == (shape, texture, True)
    assert not forbidden_words(split.shape)  # SewingGPT never sees colour or material words


def test_a_request_without_fabric_gets_the_default():
    split = split_prompt("pants, ankle-length, straight cut")
    assert split == type(split)(shape="pants, ankle-length, straight cut", texture=DEFAULT_TEXTURE, texture_given=False)
    assert split_prompt("jeans").texture == "blue denim"


def test_a_request_of_fabric_words_only_keeps_them_as_the_shape_too():
    split = split_prompt("red gingham")
    assert split.texture == "red gingham" and split.shape == "red gingham"
