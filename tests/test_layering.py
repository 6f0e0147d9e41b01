"""House rules that keep the library separate from orchestration."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import jsonschema

from dresscode.data.tables import TABLES, schema_description

REPO = Path(__file__).resolve().parents[1]
FORBIDDEN = ("prefect", "flows", "tasks")


def _imports(path: Path) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text(), filename=str(path))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.append((node.lineno, node.module))
    return out


def test_library_imports_no_orchestration_except_the_cli():
    offenders = []
    for path in sorted((REPO / "dresscode").rglob("*.py")):
        if path.relative_to(REPO).as_posix() == "dresscode/cli.py":
            continue
        for line, module in _imports(path):
            if module.split(".")[0] in FORBIDDEN:
                offenders.append(f"{path.relative_to(REPO)}:{line} imports {module}")
    assert not offenders, "\n".join(offenders)


def test_cli_imports_flows_only_inside_commands():
    tree = ast.parse((REPO / "dresscode/cli.py").read_text())
    top_level = [n for n in tree.body if isinstance(n, (ast.Import, ast.ImportFrom))]
    for node in top_level:
        names = [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module or ""]
        assert not any(n.split(".")[0] in FORBIDDEN for n in names), ast.dump(node)


def test_importing_the_library_and_cli_does_not_load_prefect():
    code = ("import sys, dresscode, dresscode.cli, dresscode.data.ingest, dresscode.pattern.spec; "
            "print(any(m == 'prefect' or m.startswith('prefect.') for m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=REPO)
    assert out.stdout.strip() == "False"


def test_parquet_schemas_match_their_json_mirrors():
    from dresscode.data.captions import CAPTIONS, FAILURES
    from dresscode.generate.chunk import MANIFEST as GENERATED
    from dresscode.tokens.shards import shard_schema

    tables = {**TABLES, "token_shard": shard_schema(384), "captions": CAPTIONS, "caption_failures": FAILURES,
              "generated_manifest": GENERATED}
    for name, schema in tables.items():
        mirror = json.loads((REPO / "schemas" / f"{name}.arrow.json").read_text())
        assert mirror == {"table": name, "columns": schema_description(schema)}, name


def test_real_and_canonical_specs_match_the_json_schema(template_files, garmentcode_files):
    from dresscode.pattern.spec import dumps_pattern, load_pattern

    schema = json.loads((REPO / "schemas/pattern_spec.schema.json").read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    validator = jsonschema.Draft202012Validator(schema)
    for path in template_files + garmentcode_files:
        validator.validate(json.loads(path.read_text()))
        validator.validate(json.loads(dumps_pattern(load_pattern(path))))
