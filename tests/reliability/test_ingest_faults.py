"""Ingest under hostile input and failing output: one bad item costs that item, never the batch.

Every file below a source is planned by a safe id and either kept or quarantined with a kind and a
one-line reason naming it; nothing is opened that is not a regular file; ids are unique in a dataset;
the version follows the bytes of every input; the contact sheet cannot fail a dataset; a read-only
or full output folder is one line on stderr naming the path, exit code 2.
"""

from __future__ import annotations

import copy
import errno
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from dresscode.config import IngestConfig
from dresscode.data.ingest import build_dataset, chunk_key, plan_dataset, resolve_dataset
from dresscode.data.sources import (GarmentIdError, IngestItem, ItemKind, Layout, SourceError, check_garment_id,
                                    detect_layout, garment_id_from)
from dresscode_tasks.common import retry_transient

pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="FIFOs, symlink loops and mounts: Linux")

REPO = Path(__file__).resolve().parents[2]
SAFE_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,127}")
SMALL = IngestConfig(chunk_size=64, contact_sheet_count=4)


def _is_safe(gid: str) -> bool:
    return bool(SAFE_ID.fullmatch(gid)) and ".." not in gid


def _cli(*args: str, timeout: float = 120, orchestrator: bool = False, env: dict | None = None):
    command = [sys.executable, "-m", "dresscode.cli", *args] + ([] if orchestrator else ["--no-orchestrator"])
    return subprocess.run(command, cwd=REPO, capture_output=True, text=True, timeout=timeout, env=env)


def _table(vdir: Path, name: str):
    return pq.read_table(vdir / name).to_pandas()


@pytest.fixture(scope="module")
def library_specs(tmp_path_factory) -> list[bytes]:
    """One real spec per library category (11), as written by ``dresscode ingest library``."""
    out = tmp_path_factory.mktemp("lib")
    build_dataset(["library"], out, IngestConfig(per_category=1))
    return [p.read_bytes() for p in sorted((resolve_dataset(out) / "specs").glob("*.json"))]


# --- 1. ids are safe where they are made ----------------------------------------------------------

HOSTILE_NAMES = ["..", ".", "...", ".hidden", "a/b", "../../etc/passwd", "a\x00b", "fr\u00e9nt", "caf\udce9",
                 "", "-x", "_x", "x..y", "x" * 300, "CON", " spaced name ", "a__b", "tab\tname", "\u0000"]


def test_every_name_maps_to_a_safe_deterministic_id():
    ids = [garment_id_from(n) for n in HOSTILE_NAMES]
    assert all(_is_safe(g) for g in ids), [g for g in ids if not _is_safe(g)]
    assert ids == [garment_id_from(n) for n in HOSTILE_NAMES]
    assert len(set(ids)) == len(ids), "distinct names keep distinct ids"
    for safe in ("lib_tshirt_00000", "dress_pencil", "p00000-s001", "t21_tee_00003", "a.b-c_d"):
        assert garment_id_from(safe) == safe  # names that are already safe stay as they are


@pytest.mark.parametrize("bad", ["..", "a/b", "", ".x", "x" * 129, "a\x00b", "-x", "x/../y", "a..b"])
def test_check_garment_id_refuses_unsafe_ids_in_one_line_naming_them(bad):
    with pytest.raises(GarmentIdError) as info:
        check_garment_id(bad, source="manifest.parquet")
    message = str(info.value)
    assert "\n" not in message and repr(bad)[:40] in message and "manifest.parquet" in message


def test_check_garment_id_accepts_safe_ids():
    for good in ("x", "lib_tshirt_00000", "p00000-s001", "a.b", "A" * 128):
        assert check_garment_id(good) == good


def test_a_file_named_dot_dot_json_stays_inside_the_dataset(tmp_path, library_specs):
    src = tmp_path / "src"
    src.mkdir()
    (src / "...json").write_bytes(library_specs[0])  # stem '..'
    summary = build_dataset([str(src)], tmp_path / "out", SMALL)
    vdir = resolve_dataset(tmp_path / "out")
    gid, = _table(vdir, "manifest.parquet")["garment_id"]
    assert summary["counts"]["garments"] == 1 and _is_safe(gid)
    assert (vdir / "specs" / f"{gid}.json").is_file()
    assert not [p for p in (tmp_path / "out").iterdir() if p.suffix == ".json"], "nothing written beside versions"


# --- 2. one bad file never aborts the ingest ------------------------------------------------------

def _mutants(base: dict, gcd: dict, rng: np.random.Generator) -> dict[str, tuple[str, bytes]]:
    """family -> (expected quarantine kind or None for any, a function of the RNG giving the file's bytes)."""

    def panel_of(spec):
        panels = spec["pattern"]["panels"]
        return panels[sorted(panels)[int(rng.integers(len(panels)))]]

    def deep():
        depth = int(rng.integers(5_000, 200_000))
        return ("[" * depth + "]" * depth) if rng.random() < 0.5 else ('{"a":' * depth + "1" + "}" * depth)

    def big_vertex():
        spec = copy.deepcopy(base)
        verts = panel_of(spec)["vertices"]
        verts[int(rng.integers(len(verts)))][int(rng.integers(2))] = float(rng.choice([1e200, -1e250, 1e300]))
        return json.dumps(spec)

    def huge_int():
        spec = copy.deepcopy(base)
        digits = "".join(str(d) for d in rng.integers(0, 10, 400))
        where = int(rng.integers(4))
        panel = panel_of(spec)
        big = int("9" + digits)
        if where == 0:
            panel["vertices"][0][0] = big
        elif where == 1:
            panel["translation"][int(rng.integers(3))] = big
        elif where == 2:
            spec["pattern"]["stitches"][0][0]["edge"] = big
        else:
            spec["properties"]["note"] = 2 ** 64 + int(rng.integers(1000))  # beyond what orjson writes
        return json.dumps(spec)

    def huge_circle():
        spec = copy.deepcopy(gcd)
        panel = panel_of(spec)
        panel["edges"][int(rng.integers(len(panel["edges"])))]["curvature"] = {
            "type": "circle", "params": [float(rng.choice([1e200, 1e300, 1.7e308])), 0, 1]}
        return json.dumps(spec)

    def latin1():
        label = "".join(rng.choice(list("\u00e9\u00eb\u00e4\u00fc\u00f1\u00df"), 6))
        return json.dumps({**base, "properties": {**base["properties"], "label": label}}, ensure_ascii=False) \
            .encode("latin-1")

    def random_bytes():
        return b"\xff" + rng.bytes(int(rng.integers(1, 4096)))

    def truncated():
        text = json.dumps(base)
        return text[:int(rng.integers(1, len(text) - 1))]

    def blank():
        return " " * int(rng.integers(0, 5))

    def wrong_top():
        return ["[1, 2]", '"a spec"', "42", "null", "true", "[]"][int(rng.integers(6))]

    # a vertex at 1e200 overflows in geometry, or validation refuses the seams it makes first
    return {"deep": ("too_deep", deep), "bigvertex": (None, big_vertex), "hugeint": ("overflow", huge_int),
            "circle": ("bad_curvature", huge_circle), "latin1": ("not_utf8", latin1),
            "randombytes": ("not_utf8", random_bytes), "truncated": ("invalid_json", truncated),
            "blank": ("invalid_json", blank), "wrongtop": ("wrong_type", wrong_top)}


def _hostile_folder(root: Path, good_specs: list[bytes], *, per_family: int, seed: int = 0):
    """Real specs among many bad files (ids by name: good_*, bad_<family>_*) and a few oddly named ones.

    Returns (good id -> bytes of the top-level good files, bad id -> expected kind (None: any), how
    many oddly named good files, {name: (kind, reason fragment)} of the oddly named bad ones, files)."""
    rng = np.random.default_rng(seed)
    root.mkdir(parents=True)
    base = json.loads(good_specs[0])
    gcd = next(json.loads(s) for s in good_specs if b'"cubic"' in s)
    good = {}
    for k, data in enumerate(good_specs[:-4]):
        (root / f"good_{k:03d}.json").write_bytes(data)
        good[f"good_{k:03d}"] = data
    bad: dict[str, str | None] = {}
    for family, (kind, make) in _mutants(base, gcd, rng).items():
        for k in range(per_family):
            data = make()
            (root / f"bad_{family}_{k:03d}.json").write_bytes(data if isinstance(data, bytes) else data.encode())
            bad[f"bad_{family}_{k:03d}"] = kind
    os.symlink("bad_loop.json", root / "bad_loop.json")
    bad["bad_loop"] = "unreadable"
    os.symlink("nowhere/at/all.json", root / "bad_dangling.json")
    bad["bad_dangling"] = "unreadable"
    os.mkfifo(root / "bad_fifo.json")
    bad["bad_fifo"] = "not_regular"
    (root / "bad_folder.json").mkdir()
    bad["bad_folder"] = "not_regular"
    long_name = "L" * 245 + ".json"  # 250 characters: the temp file name of its spec overflowed NAME_MAX
    (root / long_name).write_bytes(good_specs[-4])
    (root / ("B" * 245 + ".json")).write_bytes(json.dumps({**base, "pattern": {"panels": {}}}).encode())
    (root / "sub").mkdir()
    (root / "sub" / "good_000.json").write_bytes(good_specs[-1])  # same stem as a top-level file
    (root / "sub" / "good_001.json").write_bytes(good_specs[-2])
    os.mkfifo(root / "sub" / "x.json")
    (root / os.fsdecode(b"caf\xe9.json")).write_bytes(good_specs[-3])  # a file name that is not UTF-8
    extra_good = 4  # LLL...json, sub/good_000, sub/good_001, caf?.json
    extra_bad = {"long": ("empty_pattern", "B" * 40), "sub_fifo": ("not_regular", "sub/x.json")}
    files = len(good) + len(bad) + extra_good + len(extra_bad)
    return good, bad, extra_good, extra_bad, files


def _good_specs(library_specs: list[bytes], shared_data: Path) -> list[bytes]:
    gcd = sorted((shared_data / "specs-garmentcode").glob("*_specification.json"))
    return library_specs + [p.read_bytes() for p in gcd]


@pytest.mark.timeout(300)
def test_hostile_folder_keeps_every_good_spec_and_quarantines_every_bad_one(tmp_path, library_specs, shared_data):
    specs = _good_specs(library_specs, shared_data)
    good, bad, extra_good, extra_bad, files = _hostile_folder(tmp_path / "hostile", specs, per_family=22)
    assert files >= 200
    summary = build_dataset([str(tmp_path / "hostile")], tmp_path / "out", SMALL)
    vdir = resolve_dataset(tmp_path / "out")
    manifest, quarantine = _table(vdir, "manifest.parquet"), _table(vdir, "quarantine.parquet")
    assert summary["counts"]["planned"] == files
    assert len(manifest) == len(good) + extra_good == summary["counts"]["garments"]
    assert set(good) <= set(manifest["garment_id"])
    assert len(quarantine) == len(bad) + len(extra_bad)
    assert all(_is_safe(g) for g in manifest["garment_id"]) and all(_is_safe(g) for g in quarantine["input"])
    assert manifest["garment_id"].is_unique and quarantine["input"].is_unique
    for gid in manifest["garment_id"]:
        assert (vdir / "specs" / f"{gid}.json").is_file()
    q = quarantine.set_index("input")
    wrong = {gid: (kind, q.loc[gid, "kind"]) for gid, kind in bad.items() if kind and q.loc[gid, "kind"] != kind}
    assert not wrong, f"expected vs actual kinds: {wrong}"
    for gid in bad:
        reason = q.loc[gid, "reason"]
        assert "\n" not in reason and f"{gid}.json" in reason, reason
    for kind, fragment in extra_bad.values():
        hit = quarantine[quarantine["reason"].str.contains(fragment, regex=False)]
        assert len(hit) == 1 and hit["kind"].iloc[0] == kind, (fragment, hit)
    assert summary["counts"]["quarantine_reasons"] == quarantine["kind"].value_counts().to_dict()


def test_retry_transient_retries_only_transient_failures():
    class Failed:
        def __init__(self, exc):
            self.exc = exc

        def result(self):
            raise self.exc

    def retried(exc) -> bool:
        return retry_transient(None, None, Failed(exc))

    for code in (errno.ENAMETOOLONG, errno.ENOENT, errno.EACCES, errno.EROFS, errno.EISDIR, errno.ENOTDIR,
                 errno.ELOOP, errno.EINVAL, errno.ENOSPC):
        assert not retried(OSError(code, os.strerror(code), "/some/file")), errno.errorcode[code]
    assert not retried(OSError("no errno"))
    for code in (errno.EIO, errno.ETIMEDOUT, errno.EAGAIN, errno.ECONNRESET):
        assert retried(OSError(code, os.strerror(code))), errno.errorcode[code]
    assert retried(ConnectionRefusedError()) and retried(TimeoutError())
    assert not retried(ValueError("bad input")) and not retried(RecursionError())


@pytest.mark.timeout(600)
def test_hostile_folder_through_the_prefect_flow(tmp_path, library_specs, shared_data):
    """``dresscode ingest`` under the default orchestrator: exit 0, the same dataset contract."""
    specs = _good_specs(library_specs, shared_data)
    good, bad, extra_good, extra_bad, files = _hostile_folder(tmp_path / "hostile", specs, per_family=3)
    env = {k: v for k, v in os.environ.items() if not k.startswith("PREFECT_")}
    env["PREFECT_HOME"] = str(tmp_path / "prefect")
    run = _cli("ingest", str(tmp_path / "hostile"), "--out", str(tmp_path / "out"), "--chunk-size", "16",
               orchestrator=True, timeout=540, env=env)
    assert run.returncode == 0, run.stderr[-3000:]
    assert "Traceback" not in run.stderr, run.stderr[-3000:]
    kept = len(good) + extra_good
    assert f"garments: {kept} " in run.stdout and f"quarantined: {len(bad) + len(extra_bad)}," in run.stdout, \
        run.stdout
    vdir = resolve_dataset(tmp_path / "out")
    assert len(_table(vdir, "manifest.parquet")) == kept


# --- 3. the contact sheet cannot fail a dataset ---------------------------------------------------

def test_contact_sheet_failure_is_recorded_and_the_dataset_completes(tmp_path, library_specs, monkeypatch):
    import dresscode.pattern.draw

    def broken(*args, **kwargs):
        raise ValueError("repeats may not contain negative values.")

    monkeypatch.setattr(dresscode.pattern.draw, "contact_sheet", broken)
    src = tmp_path / "src"
    src.mkdir()
    (src / "x.json").write_bytes(library_specs[0])
    summary = build_dataset([str(src)], tmp_path / "out", SMALL)
    vdir = resolve_dataset(tmp_path / "out")
    recorded = json.loads((vdir / "dataset.json").read_text())
    assert recorded["contact_sheet"] is None and "negative values" in recorded["contact_sheet_error"]
    assert summary["counts"]["garments"] == 1
    assert build_dataset([str(src)], tmp_path / "out", SMALL)["cached"]


def test_an_absurd_accepted_spec_does_not_fail_the_dataset(tmp_path, library_specs):
    """A spec in micrometre units (every coordinate ~1e300 cm) once made the contact sheet raise."""
    spec = json.loads(library_specs[0])
    spec["properties"]["units_in_meter"] = 1e-300
    src = tmp_path / "src"
    src.mkdir()
    (src / "absurd.json").write_text(json.dumps(spec))
    with np.errstate(all="ignore"):
        summary = build_dataset([str(src)], tmp_path / "out", SMALL)
    recorded = json.loads((resolve_dataset(tmp_path / "out") / "dataset.json").read_text())
    assert summary["counts"]["garments"] + summary["counts"]["quarantined"] == 1
    if summary["counts"]["garments"]:  # accepted (no plausibility limit): the sheet failed, the dataset did not
        assert recorded["contact_sheet"] is None and recorded["contact_sheet_error"]


# --- 4. non-regular files are never opened --------------------------------------------------------

@pytest.mark.timeout(120)
def test_a_fifo_named_json_is_quarantined_without_opening_it(tmp_path, library_specs):
    src = tmp_path / "src"
    src.mkdir()
    for k in range(9):  # the layout detection reads the first few files
        os.mkfifo(src / f"a{k}.json")
    (src / "z.json").write_bytes(library_specs[0])
    run = _cli("ingest", str(src), "--out", str(tmp_path / "out"), timeout=60)
    assert run.returncode == 0, run.stderr[-2000:]
    vdir = resolve_dataset(tmp_path / "out")
    q = _table(vdir, "quarantine.parquet")
    assert list(q["kind"]) == ["not_regular"] * 9 and q["reason"].str.contains("not a regular file").all()
    assert list(_table(vdir, "manifest.parquet")["garment_id"]) == ["z"]


# --- 5. ids are unique within a dataset -----------------------------------------------------------

def test_same_stem_in_two_folders_gives_two_garments(tmp_path, library_specs):
    src = tmp_path / "src"
    for folder, spec in (("a", library_specs[0]), ("b", library_specs[1]), ("c", library_specs[1])):
        (src / folder).mkdir(parents=True)
        (src / folder / "x.json").write_bytes(spec)
    summary = build_dataset([str(src)], tmp_path / "out", SMALL)
    vdir = resolve_dataset(tmp_path / "out")
    manifest = _table(vdir, "manifest.parquet")
    assert sorted(manifest["garment_id"]) == ["a__x", "b__x"]
    assert summary["counts"]["duplicates"] == 1  # c/x.json has b/x.json's content: dropped, b's file kept
    for gid in manifest["garment_id"]:
        assert (vdir / "specs" / f"{gid}.json").is_file()
    assert _table(vdir, "quarantine.parquet")["input"].tolist() == ["c__x"]


def test_the_same_id_from_two_sources_fails_the_plan_naming_it(tmp_path, library_specs):
    for folder in ("one", "two"):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "x.json").write_bytes(library_specs[0])
        (tmp_path / folder / "y.json").write_bytes(library_specs[1])
    with pytest.raises(SourceError, match=r"2 garment ids .*'x'.*one.*two") as info:
        plan_dataset([str(tmp_path / "one"), str(tmp_path / "two")], tmp_path / "out", SMALL)
    assert "\n" not in str(info.value)
    run = _cli("ingest", str(tmp_path / "one"), str(tmp_path / "two"), "--out", str(tmp_path / "out"))
    assert run.returncode == 2 and "garment ids" in run.stderr.strip().splitlines()[-1]


@pytest.fixture(scope="module")
def generated(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("gen") / "G"
    run = _cli("generate", "--prompt", "a t-shirt", "--prompt", "a skirt", "--count", "2", "--out", str(out),
               "--stages", "pattern", timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    return out


@pytest.mark.timeout(900)
def test_generate_output_is_its_own_layout_with_the_manifest_ids(generated, tmp_path):
    assert detect_layout(str(generated)) is Layout.GENERATED
    rows = _table(generated, "manifest.parquet")
    summary = build_dataset([str(generated)], tmp_path / "out", SMALL)
    vdir = resolve_dataset(tmp_path / "out")
    manifest = _table(vdir, "manifest.parquet").set_index("garment_id")
    valid = rows[rows["valid"]].set_index("garment_id")
    assert summary["sources"] == {str(generated): "generated"}
    assert summary["counts"]["planned"] == len(rows) == 4
    assert set(manifest.index) | set(_table(vdir, "quarantine.parquet")["input"]) == set(rows["garment_id"])
    assert set(manifest.index) <= set(valid.index) and len(manifest) >= 1
    assert (manifest["category"] == valid.loc[manifest.index, "category"]).all()


def _as_garment_library(generated: Path, folder: Path, ids: list[str] | None = None) -> Path:
    """A garment library's layout (garments/<id>/pattern.json, the product's manifest columns) made from the
    pattern library ``generated``, with the manifest rows of ``ids`` (default: all, in order)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    rows = _table(generated, "manifest.parquet")
    ids = list(rows["garment_id"]) if ids is None else ids
    by_id = rows.set_index("garment_id")
    for gid in set(ids):
        (folder / "garments" / gid).mkdir(parents=True, exist_ok=True)
        shutil.copy(generated / "patterns" / gid / "pattern.json", folder / "garments" / gid / "pattern.json")
    pq.write_table(pa.Table.from_pylist([
        {"garment_id": gid, "category": by_id.loc[gid, "category"], "folder": f"garments/{gid}",
         "pattern_status": "ok" if by_id.loc[gid, "valid"] else "failed",
         "pattern_reason": None if by_id.loc[gid, "valid"] else "invalid"} for gid in ids]),
        folder / "manifest.parquet")
    return folder


def test_drape_plans_a_generate_output_by_its_manifest_ids(generated, tmp_path):
    """Every file of a generate output is pattern.json: drape names each garment by its manifest row."""
    from dresscode.drape.batch import plan_items

    rows = _table(generated, "manifest.parquet")
    garments = _as_garment_library(generated, tmp_path / "L")
    for source in (generated, garments):
        items = plan_items(str(source), tmp_path / f"drape-{source.name}")
        assert [i.garment_id for i in items] == list(rows["garment_id"])
        assert [Path(i.spec_path).parent.name for i in items] == list(rows["garment_id"])
        assert [i.category for i in items] == list(rows["category"])
        assert len({i.out_dir for i in items}) == len(items)
    summary = build_dataset([str(garments)], tmp_path / "ds", SMALL)
    assert summary["sources"] == {str(garments): "generated"} and summary["counts"]["planned"] == len(rows)


def test_two_manifest_rows_of_one_id_are_an_error_never_a_silent_drop(generated, tmp_path):
    from dresscode.drape.batch import plan_items

    gid = _table(generated, "manifest.parquet")["garment_id"][0]
    twice = _as_garment_library(generated, tmp_path / "L", [gid, gid])
    with pytest.raises(SourceError, match=f"'{gid}'"):
        plan_items(str(twice), tmp_path / "drape")
    run = _cli("ingest", str(twice), "--out", str(tmp_path / "ds"))
    assert run.returncode == 2 and gid in run.stderr.strip().splitlines()[-1]


# --- 6. the version follows the contents ----------------------------------------------------------

def test_an_edited_spec_is_ingested_again(tmp_path, library_specs):
    src = tmp_path / "src"
    src.mkdir()
    (src / "x.json").write_bytes(library_specs[0])
    first = build_dataset([str(src)], tmp_path / "out", SMALL)
    (src / "x.json").write_bytes(library_specs[1])  # same name, same count, other garment
    second = build_dataset([str(src)], tmp_path / "out", SMALL)
    assert not second["cached"] and second["version"] != first["version"]
    vdir = resolve_dataset(tmp_path / "out")
    assert json.loads((vdir / "specs" / "x.json").read_text()) == json.loads(library_specs[1])


def test_an_edited_template_changes_the_version(tmp_path, template_files):
    src = tmp_path / "templates"
    src.mkdir()
    tee = next(f for f in template_files if f.name == "tee.json")
    shutil.copy(tee, src / "tee.json")
    config = IngestConfig(per_template=2)
    first = plan_dataset([str(src)], tmp_path / "out", config)
    spec = json.loads(tee.read_text())
    spec["properties"]["edited"] = True
    (src / "tee.json").write_text(json.dumps(spec))
    assert plan_dataset([str(src)], tmp_path / "out", config).version != first.version


def test_the_chunk_key_follows_the_contents():
    a = IngestItem("x", "src", ItemKind.FILE, None, None, path="src/x.json", sha256="0" * 64)
    b = IngestItem("x", "src", ItemKind.FILE, None, None, path="src/x.json", sha256="1" * 64)
    assert chunk_key([a], SMALL) != chunk_key([b], SMALL)


# --- 7. a failing output folder is one line naming it ---------------------------------------------

def _mounted_run(tmp_path: Path, options: str, source: Path) -> subprocess.CompletedProcess:
    """``dresscode ingest SOURCE --out DIR/ds`` with a tmpfs mounted on DIR in a private mount namespace."""
    target = tmp_path / "mnt"
    target.mkdir()
    if not shutil.which("unshare"):
        pytest.skip("unshare(1) not found: cannot mount a private tmpfs")
    probe = subprocess.run(["unshare", "-rm", "mount", "-t", "tmpfs", "-o", options, "tmpfs", str(target)],
                           capture_output=True, text=True)
    if probe.returncode:
        pytest.skip(f"mounting a tmpfs is not permitted here: {probe.stderr.strip()}")
    script = 'mount -t tmpfs -o "$1" tmpfs "$2" && shift 2 && exec "$@"'
    command = ["unshare", "-rm", "sh", "-c", script, "sh", options, str(target), sys.executable, "-m",
               "dresscode.cli", "ingest", str(source), "--out", str(target / "ds"), "--no-orchestrator"]
    return subprocess.run(command, cwd=REPO, capture_output=True, text=True, timeout=120)


def _assert_one_line_error(run: subprocess.CompletedProcess, path: Path, reason: str) -> None:
    assert run.returncode == 2, run.stderr[-3000:]
    assert "Traceback" not in run.stderr, run.stderr[-3000:]
    last = run.stderr.strip().splitlines()[-1]
    assert last.startswith("dresscode ingest: error: ") and str(path) in last and reason in last, last


def test_read_only_output_folder_is_one_line_exit_2(tmp_path, library_specs):
    src = tmp_path / "src"
    src.mkdir()
    (src / "x.json").write_bytes(library_specs[0])
    if os.geteuid() != 0:
        out = tmp_path / "ro"
        out.mkdir()
        out.chmod(0o555)
        try:
            run = _cli("ingest", str(src), "--out", str(out / "ds"))
        finally:
            out.chmod(0o755)
        _assert_one_line_error(run, out / "ds", "Permission denied")
        return
    # root writes through chmod 555: a read-only tmpfs instead
    _assert_one_line_error(_mounted_run(tmp_path, "ro,size=1m", src), tmp_path / "mnt" / "ds",
                           "Read-only file system")


def test_full_disk_is_one_line_exit_2(tmp_path, shared_data):
    src = tmp_path / "src"
    src.mkdir()
    for k in range(8):  # ~850 kB of specs for a 512 kB disk
        for f in sorted((shared_data / "specs-garmentcode").glob("*_specification.json")):
            shutil.copy(f, src / f"{k:02d}_{f.name}")
    run = _mounted_run(tmp_path, "size=512k", src)
    _assert_one_line_error(run, tmp_path / "mnt" / "ds", "No space left on device")
