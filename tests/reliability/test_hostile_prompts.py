"""Hostile prompts through every command that takes one: pattern, complete, generate, texture.

Every prompt meets one check (``dresscode.generate.prompts.check_prompt``): an empty or whitespace
prompt, one past 2,000 characters, one with a control character (a NUL, a terminal escape) or with
bytes that are not UTF-8 is refused with exit code 2 and one line naming the problem; line breaks
and tabs are spaces; markup is text, and every file that records a prompt stays well formed
(generation.json and material.json are JSON holding the prompt as given, the SVG is XML that
carries no markup of it, and the contact sheet is drawn).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from dresscode.cli import main
from dresscode.generate.cli import _prompts_file
from dresscode.generate.prompts import MAX_PROMPT_CHARS, read_prompts
from tests.reliability.commands import command_env

FAST = ["--candidates", "1", "--rounds", "1", "--attempts", "2"]  # one draw of the shipped model: seconds

REFUSED = {  # prompt -> what the one line says
    "": "empty prompt",
    " \t \n ": "empty prompt",
    "a" * 100_000: f"the limit is {MAX_PROMPT_CHARS:,}",
    "a" * (MAX_PROMPT_CHARS + 1): f"the limit is {MAX_PROMPT_CHARS:,}",
    "a skirt\x00": "control character U+0000",
    "\x1b[31ma red skirt\x1b[0m": "control character U+001B",
    "a skirt\x07": "control character U+0007",
    "a skirt \udcff": "not UTF-8 text",
}
MARKUP = ["<script>alert(1)</script> a knee-length skirt", "a skirt](javascript:alert(1)) & <b>flared</b>"]
NEWLINES = {"a knee-length skirt,\nflared": "a knee-length skirt, flared",
            "t-shirt\r\nshort sleeves\r": "t-shirt short sleeves"}


def _one_line(err: str, command: str, says: str) -> None:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err[-2000:]
    assert lines[0].startswith(f"dresscode {command}: error: ") and says in lines[0], lines[0]
    assert "\x1b" not in lines[0] and "\x00" not in lines[0]  # the bad characters are shown escaped
    assert len(lines[0]) < 400  # a 100 kB prompt is not echoed


def _partial(tmp_path: Path) -> Path:
    from dresscode.garments.library import templates_for
    from dresscode.garments.template import Template
    from dresscode.pattern.spec import save_pattern

    pattern = Template.from_spec(templates_for()["sleeveless_top"], name="top").sample(np.random.default_rng(0)).pattern
    return save_pattern(pattern, tmp_path / "partial.json")


# --- refused: one line, exit code 2, nothing written -----------------------------------------------


@pytest.mark.parametrize("prompt", list(REFUSED), ids=lambda p: ascii(p)[:24])
def test_a_bad_prompt_is_refused_by_every_command(prompt, tmp_path, capsys):
    commands = {
        "pattern": ["pattern", prompt, "--out", str(tmp_path / "p")],
        "complete": ["complete", str(_partial(tmp_path)), prompt, "--out", str(tmp_path / "c")],
        "generate": ["generate", "--prompt", prompt, "--out", str(tmp_path / "g"), "--no-orchestrator"],
        "texture": ["texture", prompt, "--model", "procedural", "--out", str(tmp_path / "t"), "--size", "32"],
    }
    for command, argv in commands.items():
        assert main(argv) == 2, command
        _one_line(capsys.readouterr().err, command, REFUSED[prompt])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["partial.json"]  # no output folder was made


def test_an_empty_pattern_prompt_is_refused_as_generate_refuses_it(tmp_path):
    """The command as a user types it (`dresscode pattern ""` used to draw a pattern for no prompt)."""
    done = subprocess.run([sys.executable, "-m", "dresscode.cli", "pattern", "", "--out", "p"], cwd=tmp_path,
                          env=command_env(tmp_path / "prefect"), capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    _one_line(done.stderr, "pattern", "empty prompt")


def test_bytes_that_are_not_utf8_are_refused(tmp_path):
    """argv is decoded with surrogate escapes: an undecodable byte reaches the check as a lone surrogate."""
    done = subprocess.run([sys.executable.encode(), b"-m", b"dresscode.cli", b"texture", b"red \xff cotton",
                           b"--model", b"procedural", b"--out", b"t"], cwd=tmp_path,
                          env=command_env(tmp_path / "prefect"), capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    _one_line(done.stderr, "texture", "not UTF-8 text")
    assert not (tmp_path / "t").exists()


@pytest.mark.parametrize("line, says", [
    ("", "empty prompt"), (json.dumps({"prompt": "   "}), "empty prompt"),
    (json.dumps({"prompt": "a skirt\u0000"}), "control character U+0000"),
    (json.dumps({"prompt": "\u001b[2J a skirt"}), "control character U+001B"),
    (json.dumps({"prompt": "x" * 5000}), f"the limit is {MAX_PROMPT_CHARS:,}"),
    (json.dumps({"prompt": ["a", "skirt"]}), '"prompt" must be a string'),
], ids=["blank-json", "whitespace", "nul", "escape", "long", "not-text"])
def test_a_bad_line_of_a_prompts_file_is_refused_naming_the_file_and_line(line, says, tmp_path, capsys):
    path = tmp_path / "prompts.jsonl"
    path.write_text(json.dumps({"prompt": "a knee-length skirt"}) + "\n" + (line or '{"prompt": ""}') + "\n")
    assert main(["generate", str(path), "--out", str(tmp_path / "g"), "--no-orchestrator"]) == 2
    _one_line(capsys.readouterr().err, "generate", f"{path}:2: ")
    assert not (tmp_path / "g").exists()


def test_raw_control_bytes_in_a_plain_prompts_file_are_refused(tmp_path, capsys):
    path = tmp_path / "prompts.txt"
    path.write_bytes(b"a knee-length skirt\nt-shirt\x00, short sleeves\n")
    assert main(["generate", str(path), "--out", str(tmp_path / "g"), "--no-orchestrator"]) == 2
    _one_line(capsys.readouterr().err, "generate", f"{path}:2: prompt 't-shirt\\x00, short sleeves': control")


# --- accepted: written safely ----------------------------------------------------------------------


def _check_svg(path: Path) -> None:
    svg = path.read_bytes()
    ET.fromstring(svg)  # well-formed XML
    assert b"<script" not in svg and b"javascript:" not in svg and b"<b>" not in svg


@pytest.mark.parametrize("prompt", MARKUP + list(NEWLINES), ids=lambda p: ascii(p)[:20])
def test_pattern_writes_markup_and_line_breaks_safely(prompt, tmp_path, capsys):
    assert main(["pattern", prompt, "--out", str(tmp_path / "p"), *FAST]) in (0, 1)  # 1: drawn, not valid
    facts = json.loads((tmp_path / "p" / "generation.json").read_text())
    assert facts["prompt"] == NEWLINES.get(prompt, prompt)
    _check_svg(tmp_path / "p" / "pattern.svg")
    json.loads((tmp_path / "p" / "pattern.json").read_text())


def test_complete_writes_a_markup_prompt_safely(tmp_path, capsys):
    assert main(["complete", str(_partial(tmp_path)), MARKUP[1] + "\nwith a skirt", "--out", str(tmp_path / "c"),
                 *FAST]) in (0, 1)
    assert json.loads((tmp_path / "c" / "generation.json").read_text())["prompt"] == MARKUP[1] + " with a skirt"
    _check_svg(tmp_path / "c" / "pattern.svg")


def test_generate_keeps_the_contact_sheet_and_the_records_well_formed(tmp_path, capsys):
    """--prompt texts and a JSONL file with markup and line breaks: the contact sheet is drawn (a prompt with a
    line break used to drop it without a word), the manifest holds each prompt as checked."""
    path = tmp_path / "prompts.jsonl"
    path.write_text("".join(json.dumps({"prompt": p}) + "\n" for p in MARKUP + list(NEWLINES)))
    expected = [NEWLINES.get(p, p) for p in MARKUP + list(NEWLINES)]
    flags = [a for p in MARKUP + list(NEWLINES) for a in ("--prompt", p)]
    for name, argv in {"file": [str(path)], "flags": flags}.items():
        out = tmp_path / name
        rc = main(["generate", *argv, "--out", str(out), "--stages", "pattern", "--batch-size", "4", "--attempts", "2", "--no-orchestrator"])
        assert rc == 0, capsys.readouterr().err
        summary = json.loads((out / "summary.json").read_text())
        assert summary["contact_sheet"] and summary["contact_sheet_error"] is None
        assert (out / "contact_sheet.png").stat().st_size > 1000
        manifest = pq.read_table(out / "manifest.parquet").to_pandas().sort_values("prompt_index")
        assert manifest["prompt"].tolist() == expected
        for svg in out.glob("patterns/*/pattern.svg"):
            _check_svg(svg)
    assert [json.loads(line)["prompt"] for line in (tmp_path / "flags" / "prompts.jsonl").read_text().splitlines()] \
        == expected


def test_a_prompt_that_looks_like_a_comment_or_json_stays_a_prompt(tmp_path, capsys):
    """--prompt texts are written as JSON lines: "#1 skirt" is no comment, "{a}" no broken JSONL file."""
    args = argparse.Namespace(prompts_file=None, prompt=["#1 a skirt", "{a} skirt"], out=tmp_path)
    assert [s.prompt for s in read_prompts(_prompts_file(args))] == ["#1 a skirt", "{a} skirt"]


@pytest.mark.parametrize("prompt", MARKUP + list(NEWLINES), ids=lambda p: ascii(p)[:20])
def test_texture_writes_markup_and_line_breaks_safely(prompt, tmp_path, capsys):
    assert main(["texture", prompt, "--model", "procedural", "--out", str(tmp_path / "t"), "--size", "32"]) == 0
    facts = json.loads((tmp_path / "t" / "material.json").read_text())
    assert facts["prompt"] == facts["caption"] == NEWLINES.get(prompt, prompt)
    assert (tmp_path / "t" / "preview.png").is_file()


def test_the_shipped_texture_model_takes_a_markup_prompt(tmp_path, capsys):
    prompt = MARKUP[0] + "\nred cotton"
    assert main(["texture", prompt, "--out", str(tmp_path / "t"), "--size", "64", "--steps", "2"]) == 0
    facts = json.loads((tmp_path / "t" / "material.json").read_text())
    assert facts["prompt"] == MARKUP[0] + " red cotton" and facts["model"].endswith("texture-small")
