"""Prompt files: plain text (one prompt a line) or JSONL (``{"prompt": ..., "count": ...}`` a line).

Plain text: blank lines and lines starting with ``#`` are skipped; every prompt gets the default
count. JSONL (a ``.jsonl``/``.ndjson`` file, or one whose first prompt line starts with ``{``): each
line an object with a non-empty string ``prompt`` and an optional integer ``count`` >= 1. Bad input
raises one :class:`PromptsError` naming the file and the line.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

from dresscode.errors import DressCodeError

JSONL_SUFFIXES = (".jsonl", ".ndjson")


class PromptsError(DressCodeError, ValueError):
    """A prompts file that is missing, empty or malformed (the message names the file and line)."""


@dataclass(frozen=True)
class PromptSpec:
    prompt: str
    count: int  # samples of this prompt


def read_prompts(path: str | os.PathLike, *, count: int = 1) -> list[PromptSpec]:
    """The prompts of ``path``; ``count`` is the samples of prompts whose line gives none."""
    path = Path(path)
    if not path.is_file():
        raise PromptsError(f"{path}: no such prompts file")
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except UnicodeDecodeError as err:
        raise PromptsError(f"{path}: not UTF-8 text ({err.reason} at byte {err.start})") from None
    numbered = [(n, line.strip()) for n, line in enumerate(lines, 1)
                if line.strip() and not line.lstrip().startswith("#")]
    if not numbered:
        raise PromptsError(f"{path}: no prompts (one a line, or JSONL {{\"prompt\": ..., \"count\": ...}})")
    jsonl = path.suffix.lower() in JSONL_SUFFIXES or numbered[0][1].startswith("{")
    return [_json_line(path, n, line, count) if jsonl else PromptSpec(line, count) for n, line in numbered]


def _json_line(path: Path, n: int, line: str, default: int) -> PromptSpec:
    try:
        obj = json.loads(line)
    except json.JSONDecodeError as err:
        raise PromptsError(f"{path}:{n}: not JSON ({err.msg}); a JSONL prompts file has one object a line") from None
    if not isinstance(obj, dict):
        raise PromptsError(f"{path}:{n}: expected an object like {{\"prompt\": \"a skirt\", \"count\": 4}}")
    prompt, number = obj.get("prompt"), obj.get("count", default)
    if not isinstance(prompt, str) or not prompt.strip():
        raise PromptsError(f"{path}:{n}: \"prompt\" must be a non-empty string, got {prompt!r}")
    if isinstance(number, bool) or not isinstance(number, int) or number < 1:
        raise PromptsError(f"{path}:{n}: \"count\" must be an integer >= 1, got {number!r}")
    return PromptSpec(prompt.strip(), number)
