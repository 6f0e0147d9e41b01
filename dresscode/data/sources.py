"""Dataset sources: layout detection, safe garment ids and the plan of work items.

A source is ``"library"`` (the project's own templates, sampled N per category) or a path whose
layout is detected:

- ``generated``: the output of ``dresscode generate``: a pattern library (``manifest.parquet`` and
  ``patterns/<id>/pattern.json``) or a garment library (``manifest.parquet`` and
  ``garments/<id>/pattern.json``): ids and categories from the manifest (never from file names:
  every file is ``pattern.json``), the patterns it marks invalid quarantined with the generator's
  reason;
- ``templates-2021``: a folder of 2021 parametric templates (JSON with a ``parameters`` section),
  sampled N per template;
- ``dataset-2021``: the 2021 dataset layout ``<type>_<N>/<type>_<ID>/specification.json``, with the
  failure lists of ``dataset_properties.json`` honoured when present;
- ``garmentcodedata``: GarmentCodeData folders (``<name>/<name>_specification.json`` below any
  depth), skipping garments listed as failed in ``dataset_properties*.json`` / ``*failed*.txt``;
- ``loose-specs``: spec files anywhere below the path (or one file).

Garment ids name files and folders downstream (``specs/<id>.json``, ``drape OUT/<id>/``), so every
id is made by :func:`garment_id_from` and matches ``[A-Za-z0-9][A-Za-z0-9._-]{0,127}`` without
``..``; :func:`check_garment_id` refuses anything else. Ids of spec files follow their path below
the source (``a/x.json`` -> ``a__x``; a flat folder keeps the file stems): an id depends on its file
alone, so adding a file never renames another garment (nor moves it between splits). Two items with
one id are an error of the plan, never a silent overwrite.

Planning parses no pattern: it reads every file item's bytes once for their sha256 (the dataset
version follows contents, not names) and yields small, picklable :class:`IngestItem` records that a
worker turns into a garment (sample or load, validate, write). Only regular files are opened (a
FIFO would block); a file that cannot be read is an item carrying its quarantine reason.
"""

from __future__ import annotations

import enum
import hashlib
import json
import os
import re
import stat
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from dresscode.errors import DressCodeError, PatternError, is_transient

LIBRARY = "library"
MAX_SPEC_BYTES = 64 << 20  # the largest real spec is ~50 kB; beyond this a file is refused, never parsed
_ID_LENGTH = 128
_SAFE_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,127}")


def _category_2021(name: str) -> str | None:
    """Category (common name) of a 2021 template or dataset garment; one table in garments.categories."""
    from dresscode.garments.categories import category_of_2021_template

    cat = category_of_2021_template(name)
    return None if cat is None else cat.value


class Layout(enum.Enum):
    LIBRARY = "library"
    GENERATED = "generated"
    TEMPLATES_2021 = "templates-2021"
    DATASET_2021 = "dataset-2021"
    GARMENTCODEDATA = "garmentcodedata"
    LOOSE_SPECS = "loose-specs"


class ItemKind(enum.Enum):
    SAMPLE = "sample"  # draw from a parametric template
    FILE = "file"      # read one spec file


@dataclass(frozen=True)
class IngestItem:
    """One garment to produce. Small and picklable: it crosses process and task boundaries."""

    garment_id: str
    source: str               # "library" or the source path as given
    kind: ItemKind
    template: str | None      # template name (samples and 2021 dataset files)
    category: str | None      # category when the source tells it
    path: str | None = None   # template file (2021 template samples) or spec file
    index: int = 0            # sample index within its template
    seed: int = 0             # the sample's own seed
    sha256: str = ""          # of the bytes of ``path`` when planned ("" for library samples)
    problem_kind: str | None = None  # set when planning already knows the item is quarantined ...
    problem: str | None = None       # ... with this one-line reason


class SourceError(DressCodeError, ValueError):
    """A source path that does not exist or whose layout is not recognised."""


class GarmentIdError(DressCodeError, ValueError):
    """A garment id that is not safe as a file or folder name."""


# --- garment ids ---------------------------------------------------------------------------------

def _id_problem(garment_id) -> str | None:
    if not isinstance(garment_id, str):
        return f"must be a string, got {type(garment_id).__name__}"
    if not garment_id:
        return "is empty"
    if len(garment_id) > _ID_LENGTH:
        return f"is longer than {_ID_LENGTH} characters ({len(garment_id)})"
    if ".." in garment_id:
        return "contains '..'"
    if not _SAFE_ID.fullmatch(garment_id):
        return "must start with a letter or digit and hold only letters, digits, '.', '_' and '-'"
    return None


def check_garment_id(garment_id: str, *, source: str | os.PathLike | None = None) -> str:
    """``garment_id`` when it is safe as a file or folder name, else :class:`GarmentIdError` naming it."""
    problem = _id_problem(garment_id)
    if problem:
        shown = repr(garment_id) if len(repr(garment_id)) <= 80 else repr(garment_id)[:77] + "..."
        where = "" if source is None else f"{source}: "
        raise GarmentIdError(f"{where}garment id {shown} {problem}")
    return garment_id


def garment_id_from(name: str) -> str:
    """A safe garment id for any file or folder name; a name that is already safe is its own id.

    Otherwise: runs of other characters become ``_``, runs of dots one dot, leading ``._-`` go, and
    ``-`` plus 8 hex digits of the name's sha256 follow (so distinct names keep distinct ids).
    """
    if _id_problem(name) is None:
        return name
    digest = hashlib.sha256(name.encode("utf-8", "surrogatepass")).hexdigest()[:8]
    safe = re.sub(r"\.{2,}", ".", re.sub(r"[^A-Za-z0-9._-]+", "_", name)).lstrip("._-")
    return f"{safe[:_ID_LENGTH - 9] or 'unnamed'}-{digest}"


def _spec_file_id(f: Path, root: Path) -> str:
    """The id of a spec file from its path below the source: ``a/b/x.json`` -> ``a__b__x``.

    GarmentCode's ``<name>/<name>_specification.json`` and the 2021 ``<name>/specification.json``
    name the garment by their folder: that last part is dropped."""
    parts = list(f.relative_to(root).parts) if f != root else [f.name]
    last = parts[-1].removesuffix(".json").removesuffix("_specification")
    parts[-1] = last
    if len(parts) > 1 and last in ("specification", parts[-2]):
        parts.pop()
    return garment_id_from("__".join(parts))


def check_unique_ids(items: Sequence[IngestItem]) -> None:
    """Raise :class:`SourceError` listing the first few ids that more than one item has."""
    by_id: dict[str, list[IngestItem]] = {}
    for item in items:
        by_id.setdefault(item.garment_id, []).append(item)
    clashes = [(gid, same) for gid, same in by_id.items() if len(same) > 1]
    if not clashes:
        return
    shown = "; ".join(f"'{gid}' from " + " and ".join(i.path or f"{i.source}:{i.template}" for i in same[:3])
                      for gid, same in clashes[:3])
    more = f"; and {len(clashes) - 3} more" if len(clashes) > 3 else ""
    raise SourceError(f"{len(clashes)} garment ids occur more than once: {shown}{more} "
                      "(ingest such sources into separate datasets, or rename the files)")


# --- reading files -------------------------------------------------------------------------------

def read_regular(path: str | os.PathLike, *, limit: int = MAX_SPEC_BYTES) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes; a :class:`PatternError` naming it else.

    Nothing but a regular file is opened: a FIFO would block the reader until someone writes. A
    transient I/O error (:func:`~dresscode.errors.is_transient`) propagates as it is: a retry may read it."""
    try:
        if not stat.S_ISREG(mode := os.stat(path).st_mode):
            raise PatternError(f"not a regular file ({_file_type(mode)})", kind="not_regular", source=str(path))
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY)  # replaced by a FIFO since: no block
        with os.fdopen(fd, "rb") as fh:
            if not stat.S_ISREG(mode := os.fstat(fh.fileno()).st_mode):
                raise PatternError(f"not a regular file ({_file_type(mode)})", kind="not_regular", source=str(path))
            data = fh.read(limit + 1)
    except OSError as exc:
        if is_transient(exc):
            raise
        raise PatternError(f"cannot read: {exc.strerror or exc}", kind="unreadable", source=str(path)) from None
    if len(data) > limit:
        raise PatternError(f"more than the {limit} bytes a spec may have", kind="too_large", source=str(path))
    return data


def _file_type(mode: int) -> str:
    for test, name in ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device")):
        if test(mode):
            return name
    return "unknown type"


def _read_json(path: Path):
    """Parsed JSON of a small side file (template check, failure lists); errors raise ValueError."""
    try:
        return json.loads(read_regular(path).decode("utf-8"))
    except PatternError as exc:
        raise ValueError(exc.detail) from None
    except (OSError, UnicodeDecodeError, RecursionError) as exc:
        raise ValueError(str(exc)) from None


def _is_template(path: Path) -> bool:
    try:
        head = _read_json(path)
    except ValueError:
        return False
    return isinstance(head, dict) and "parameters" in head and "pattern" in head


# --- layouts and plans ---------------------------------------------------------------------------

def detect_layout(source: str) -> Layout:
    """The layout of a source (see module doc); raises :class:`SourceError` naming the path."""
    if source == LIBRARY:
        return Layout.LIBRARY
    path = Path(source)
    if not path.exists():
        raise SourceError(f"{source}: no such file or folder (sources are 'library' or a path)")
    if path.is_file():
        if path.suffix != ".json":
            raise SourceError(f"{source}: not a JSON spec file")
        return Layout.TEMPLATES_2021 if _is_template(path) else Layout.LOOSE_SPECS
    if not path.is_dir():
        raise SourceError(f"{source}: not a regular file or a folder")
    if (path / "manifest.parquet").is_file() and ((path / "patterns").is_dir() or (path / "garments").is_dir()):
        return Layout.GENERATED
    if any(path.glob("*/*/specification.json")) or any(path.glob("*/specification.json")):
        return Layout.DATASET_2021
    if any(path.rglob("*_specification.json")):
        return Layout.GARMENTCODEDATA if any(path.rglob("dataset_properties*")) else Layout.LOOSE_SPECS
    jsons = sorted(path.rglob("*.json"))
    if not jsons:
        raise SourceError(f"{source}: no spec or template files found")
    if all(_is_template(p) for p in jsons[:8]):
        return Layout.TEMPLATES_2021
    return Layout.LOOSE_SPECS


def sample_seed(master_seed: int, garment_id: str) -> int:
    """A 63-bit seed from the master seed and the garment's id (order-independent, stable)."""
    digest = hashlib.sha256(f"{master_seed}:{garment_id}".encode()).digest()
    return int.from_bytes(digest[:8], "little") >> 1


def plan_source(source: str, *, per_category: int, per_template: int, seed: int,
                library_templates: dict[str, str] | None = None) -> tuple[Layout, list[IngestItem]]:
    """The work items of one source. ``library_templates`` maps library template -> category."""
    layout = detect_layout(source)
    if layout is Layout.LIBRARY:
        return layout, _plan_library(library_templates or {}, per_category, seed)
    path = Path(source)
    if layout is Layout.GENERATED:
        return layout, plan_generated(path, source)
    if layout is Layout.TEMPLATES_2021:
        return layout, _plan_templates_2021(path, source, per_template, seed)
    if layout is Layout.DATASET_2021:
        return layout, _plan_dataset_2021(path, source)
    if layout is Layout.GARMENTCODEDATA:
        failed = _garmentcode_failures(path)
        files = [f for f in sorted(path.rglob("*_specification.json")) if f.parent.name not in failed]
        return layout, [_file_item(f, source, _spec_file_id(f, path), None, None) for f in files]
    files = [path] if path.is_file() else sorted(path.rglob("*.json"))
    return layout, [_file_item(f, source, _spec_file_id(f, path), None, None) for f in files]


def _plan_library(templates: dict[str, str], per_category: int, seed: int) -> list[IngestItem]:
    """N garments per category, spread round-robin over the category's templates (e.g. 3 skirts)."""
    by_category: dict[str, list[str]] = {}
    for name, category in sorted(templates.items()):
        by_category.setdefault(category, []).append(name)
    items = []
    for category, names in sorted(by_category.items()):
        counters = {n: 0 for n in names}
        for k in range(per_category):
            name = names[k % len(names)]
            i = counters[name]
            counters[name] += 1
            gid = garment_id_from(f"lib_{name}_{i:05d}")
            items.append(IngestItem(gid, LIBRARY, ItemKind.SAMPLE, name, category, index=i,
                                    seed=sample_seed(seed, gid)))
    return items


def _plan_templates_2021(path: Path, source: str, per_template: int, seed: int) -> list[IngestItem]:
    """``per_template`` samples of every template; the template's bytes key them (an edit re-samples)."""
    files = [path] if path.is_file() else sorted(p for p in path.rglob("*.json") if _is_template(p))
    items = []
    for f in files:
        name = f.stem
        template = _file_item(f, source, name, name, _category_2021(name))
        for i in range(per_template):
            gid = garment_id_from(f"t21_{name}_{i:05d}")
            items.append(IngestItem(gid, source, ItemKind.SAMPLE, name, template.category, path=str(f), index=i,
                                    seed=sample_seed(seed, gid), sha256=template.sha256,
                                    problem_kind=template.problem_kind, problem=template.problem))
    return items


def _file_item(f: Path, source: str, gid: str, template: str | None, category: str | None) -> IngestItem:
    """A spec file to load, with the sha256 of its bytes; one that cannot be read carries its reason.

    A transient read error too: the reason is part of the version, so the next plan reads it again."""
    try:
        digest = hashlib.sha256(read_regular(f)).hexdigest()
    except PatternError as err:
        kind, reason = err.kind, str(err)
    except OSError as err:
        kind, reason = "unreadable", f"{f}: cannot read: {err.strerror or err}"
    else:
        return IngestItem(gid, source, ItemKind.FILE, template, category, path=str(f), sha256=digest)
    return IngestItem(gid, source, ItemKind.FILE, template, category, path=str(f), problem_kind=kind, problem=reason)


def plan_generated(path: str | os.PathLike, source: str | None = None) -> list[IngestItem]:
    """One item per manifest row of a ``dresscode generate`` output (a pattern library, or a garment
    library with ``garments/<id>/``), by the manifest's own ids; two rows of one id are an error."""
    import pyarrow.parquet as pq

    path = Path(path)
    source = str(path) if source is None else source
    manifest = path / "manifest.parquet"
    garments = not (path / "patterns").is_dir()
    columns = (["garment_id", "pattern_status", "pattern_reason", "category"] if garments
               else ["garment_id", "valid", "problem", "problem_kind", "category"])
    try:
        rows = pq.read_table(manifest, columns=columns).to_pylist()
    except Exception as exc:  # noqa: BLE001 - any unreadable manifest is one error naming it
        raise SourceError(f"{manifest}: not a generate manifest ({type(exc).__name__}: {exc})") from None
    items = []
    for k, row in enumerate(rows):
        raw, category = row["garment_id"], row["category"]
        problem = _id_problem(raw)
        if problem:  # never joined to a path: a hostile manifest cannot point outside the folder
            gid = garment_id_from(str(raw))
            items.append(IngestItem(gid, source, ItemKind.FILE, None, category, problem_kind="bad_id",
                                    problem=f"{manifest}: row {k}: garment id {str(raw)[:80]!r} {problem}"))
            continue
        spec = path / ("garments" if garments else "patterns") / raw / "pattern.json"
        valid, reason = ((row["pattern_status"] == "ok", row["pattern_reason"]) if garments
                         else (row["valid"], row["problem"]))
        if not valid:
            items.append(IngestItem(raw, source, ItemKind.FILE, None, category, path=str(spec),
                                    problem_kind=(None if garments else row["problem_kind"]) or "invalid",
                                    problem=f"{spec}: invalid when generated: {reason or 'no reason given'}"))
            continue
        items.append(_file_item(spec, source, raw, None, category))
    check_unique_ids(items)
    return items


def _plan_dataset_2021(path: Path, source: str) -> list[IngestItem]:
    items = []
    batch_dirs = [path] if any(path.glob("*/specification.json")) else sorted(p for p in path.iterdir() if p.is_dir())
    for batch in batch_dirs:
        failed = _dataset_2021_failures(batch)
        for spec in sorted(batch.glob("*/specification.json")):
            name = spec.parent.name
            if name in failed:
                continue
            template = name.rsplit("_", 1)[0]
            items.append(_file_item(spec, source, garment_id_from(name), template, _category_2021(template)))
    return items


def _failure_names(data) -> set[str]:
    """Names listed in ``dataset_properties*.json`` -> ``sim.stats.fails`` (any failure kind)."""
    fails = data
    for key in ("sim", "stats", "fails"):
        fails = fails.get(key, {}) if isinstance(fails, dict) else {}
    out: set[str] = set()
    if isinstance(fails, dict):
        for names in fails.values():
            if isinstance(names, list):
                out.update(str(n) for n in names)
    return out


def _dataset_2021_failures(batch: Path) -> set[str]:
    props = batch / "dataset_properties.json"
    if not props.exists():
        return set()
    try:
        return _failure_names(_read_json(props))
    except ValueError as exc:
        raise SourceError(f"{props}: invalid JSON ({exc})") from None


def _garmentcode_failures(path: Path) -> set[str]:
    out: set[str] = set()
    for f in path.rglob("*failed*.txt"):
        try:
            text = read_regular(f).decode("utf-8")
        except (PatternError, OSError, UnicodeDecodeError) as exc:
            raise SourceError(f"{f}: unreadable failure list ({exc})") from None
        out.update(line.strip() for line in text.splitlines() if line.strip())
    for f in path.rglob("dataset_properties*.json"):
        try:
            out.update(_failure_names(_read_json(f)))
        except ValueError:
            continue
    return out


__all__ = ["GarmentIdError", "IngestItem", "ItemKind", "LIBRARY", "Layout", "SourceError", "check_garment_id",
           "check_unique_ids", "detect_layout", "garment_id_from", "plan_source", "read_regular", "sample_seed"]
