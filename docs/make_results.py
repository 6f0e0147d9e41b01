"""Write docs/RESULTS.md from the JSON files the trainers, evaluations and benchmarks wrote.

    python docs/make_results.py           # (re)write docs/RESULTS.md
    python docs/make_results.py --check   # exit 1 with a one-line summary if the page is stale

Every figure on the page is read from a file under models/ or docs/benchmarks/ and cites it; no figure
is typed here. The standard library is enough. Sections, in page order: SewingGPT (model, held-out
evaluation, sampling speed, training throughput), the texture model (model, quality, speed), drape,
the other measurements, and the benchmark files no table reads.
"""

from __future__ import annotations

import argparse
import difflib
import json
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
PAGE = DOCS / "RESULTS.md"
BENCH = DOCS / "benchmarks"
SEWINGGPT = ROOT / "models" / "sewinggpt-small"
TEXTURE = ROOT / "models" / "texture-small"

# The benchmark files measured with the shipped texture weights. A texture benchmark row records the
# model folder it loaded, not which weights were in it, so this list is the one thing kept by hand.
SHIPPED_TEXTURE_SPEED = (
    BENCH / "gpu-2026-12-21" / "texture_after.json",
    BENCH / "texture-precision-cpu-2026-12-21-h100-weights.json",
)

COMMAND = "python docs/make_results.py"


# ---------------------------------------------------------------- reading and formatting


def load(path: Path):
    """The parsed JSON of ``path``, or one clear error naming it."""
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as err:
        raise SystemExit(f"{path.relative_to(ROOT)}: cannot read JSON ({err})") from None


def bench_files(pattern: str) -> list[Path]:
    """Files under docs/benchmarks matching ``pattern`` at any depth, in path order."""
    return sorted(BENCH.rglob(pattern))


def pct(x: float | None) -> str:
    return "–" if x is None else f"{100 * x:.1f}%"


def num(x: float | None, digits: int = 3) -> str:
    """``digits`` significant figures, trailing zeros kept (0.700); whole numbers with thousands
    separators from 10**digits up."""
    if x is None:
        return "–"
    if abs(x) >= 10**digits:
        return f"{round(x):,}"
    return f"{x:#.{digits}g}".rstrip(".")


def scale(x: float | str) -> str:
    """A guidance scale as written in a config: 4, 2, 7.5."""
    return f"{float(x):g}"


def table(header: list[str], rows: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return lines + [""]


class Page:
    """The page's lines, and every source file a figure on it was read from."""

    def __init__(self) -> None:
        self.lines: list[str] = []
        self.cited: set[Path] = set()

    def cite(self, path: Path, label: str | None = None) -> str:
        """A link to ``path`` (relative to docs/), shown as its repository path or as ``label``."""
        self.cited.add(path)
        href = Path(os.path.relpath(path, DOCS)).as_posix()
        return f"[{label or path.relative_to(ROOT).as_posix()}]({href})"

    def add(self, *lines: str) -> None:
        self.lines.extend(lines)

    def text(self) -> str:
        return "\n".join(self.lines).rstrip() + "\n"


# ---------------------------------------------------------------- SewingGPT


def train_summary(config: dict) -> Path | None:
    """The run summary under docs/benchmarks whose parameters, steps and losses are the model's."""
    for path in bench_files("sewinggpt_train_summary.json"):
        run = load(path)
        if (run["params"], run["steps"], run["val_loss"]) == (
            config["param_count"], config["training"]["steps"], config["training"]["val_loss"]):
            return path
    return None


def sewinggpt_model(page: Page) -> None:
    config_path = SEWINGGPT / "config.json"
    config, src = load(config_path), page.cite(config_path)
    m, t = config["model"], config["training"]
    rows = [
        ["parameters", f"{config['param_count']:,}", src],
        ["shape", f"{m['n_layer']} layers, d {m['n_embd']}, {m['n_head']} heads, FFN {m['ffn']}", src],
        ["weights", f"{config['dtype']}, token format `{config['token_format']}`", src],
        ["text encoder", f"{config['text_encoder']['name']} ({config['text_encoder']['dim']}-d, frozen)", src],
        ["training steps / epochs", f"{t['steps']:,} / {num(t['epochs'])}", src],
        ["train loss / validation loss", f"{num(t['train_loss'])} / {num(t['val_loss'])}", src],
    ]
    summary_path = train_summary(config)
    if summary_path:
        run, src = load(summary_path), page.cite(summary_path)
        rows += [
            ["training time", f"{num(run['minutes'])} min ({run['tokens']:,} tokens)", src],
            ["hardware", f"{run['world_size']} x {run['device']}", src],
            ["training throughput (as the run summary records it)", f"{num(run['tokens_per_s'])} tokens/s", src],
        ]
    else:
        rows.append(["training time and hardware", "no run summary under docs/benchmarks matches", "–"])
    page.add("## SewingGPT (`models/sewinggpt-small`)", "", "### The model", "")
    page.add(*table(["", "value", "source"], rows))


STYLES = {"paper": "paper-style", "free": "free-wording"}  # the held-out prompts' two styles


def heldout_label(path: Path, report: dict) -> str:
    prompt_set = "set B" if path.stem.endswith("_b") else "set A"
    sampler = report["sample_config"]
    if sampler["candidates"] == 1:
        return f"{prompt_set}, first draw"
    return f"{prompt_set}, verified ({sampler['candidates']} candidates, up to {sampler['rounds']} rounds)"


def heldout_rows(reports: list[dict]) -> list[list[str]]:
    def row(name, fn):
        return [name] + [fn(r) for r in reports]

    attributes = sorted({a for r in reports for a in r["per_attribute"]} - {"category"})
    styles = sorted({s for r in reports for s in r["by_style"]})
    rows = [
        row("prompts / samples", lambda r: f"{r['prompts']} / {r['samples']}"),
        row("valid on the first try", lambda r: pct(r["first_try_validity"])),
        row("valid within the attempts", lambda r: pct(r["validity_after_retries"])),
        row("category accuracy", lambda r: pct(r["category_accuracy"])),
    ]
    rows += [row(f"category accuracy, {STYLES.get(s, s)} prompts",
                 lambda r, s=s: pct(r["by_style"].get(s, {}).get("category_accuracy"))) for s in styles]
    rows.append(row("asked attributes that agree (pooled)", lambda r: pct(r["attribute_accuracy_pooled"])))
    rows += [row(f"{a.replace('_', ' ')} (samples)", lambda r, a=a: (
        f"{pct(r['per_attribute'][a]['accuracy'])} ({r['per_attribute'][a]['samples']})"
        if a in r["per_attribute"] else "–")) for a in attributes]
    rows += [
        row("Panel L2 to the nearest validation garment, mean (median)",
            lambda r: f"{num(r['panel_l2_nearest_cm'])} cm ({num(r['panel_l2_nearest_median_cm'])})"),
        row("diversity: Panel L2 between a prompt's samples", lambda r: f"{num(r['diversity_panel_l2_cm'])} cm"),
        row("panels drawn again / flagged edges stitched",
            lambda r: f"{r['panel_redraws']} / {pct(r['flagged_edges_stitched'])}"),
        row("evaluation time", lambda r: f"{r['seconds']:,.0f} s on {r['device']}"),
    ]
    return rows


def sewinggpt_heldout(page: Page) -> None:
    paths = sorted(SEWINGGPT.glob("heldout_metrics*.json"), key=lambda p: ("verified" in p.stem, p.stem))
    reports = [load(p) for p in paths]
    header = [""] + [page.cite(p, heldout_label(p, r)) for p, r in zip(paths, reports)]
    page.add(
        "### Held-out evaluation",
        "",
        "`python -m dresscode.evaluate.sewinggpt_eval` on the prompts of "
        "`dresscode/evaluate/heldout_prompts.json` (set A) and `heldout_prompts_b.json` (set B), "
        "judged by the project's geometry attribute reader. Verified sampling keeps the candidate that "
        "same reader finds closest to the prompt, so part of its gain is by construction "
        "(`models/sewinggpt-small/model_card.md` says how much). Each column header links its report.",
        "",
    )
    page.add(*table(header, heldout_rows(reports)))


def sewinggpt_speed(page: Page) -> None:
    rows = []
    for path in bench_files("sample*.json"):
        src = page.cite(path)
        rows += [[r["device"], str(r["batch"]), r["variant"], num(r["s_per_pattern"]),
                  num(r.get("patterns_per_s")), src] for r in load(path)]
    rows.sort(key=lambda row: (row[0], int(row[1])))
    page.add(
        "### Sampling speed",
        "",
        "`benchmarks/bench_sample.py` with the shipped model and the benchmark's own prompts and sampling "
        "settings. The device is the one each row records. `generate` rows time the whole "
        "`dresscode generate` of a pattern (decoding, validation, reading the attributes).",
        "",
    )
    page.add(*table(["device", "batch", "sampler", "s a pattern", "patterns/s", "source"], rows))


def sewinggpt_mfu(page: Page) -> None:
    shipped_params = round(load(SEWINGGPT / "config.json")["param_count"] / 1e6, 3)
    by_card: dict[str, list[tuple]] = {}
    for path in bench_files("train*.json"):
        report = load(path)
        src = page.cite(path)
        for r in report["rows"]:
            name = r["config"] + (" (the shipped shape)" if r["params_M"] == shipped_params else "")
            key = (r["config"], r["batch"], r["compile"], r.get("residual", ""), path)
            row = [name, num(r["params_M"]), f"{r['batch']} x {r['length']}", "yes" if r["compile"] else "no",
                   str(r.get("dropout", "–")), r.get("residual", "–"), r.get("attention", "–"),
                   num(r["tokens_per_s"]), pct(r["MFU"]), src]
            by_card.setdefault(report["device"], []).append((key, row))
    page.add(
        "### Training throughput and MFU",
        "",
        "`benchmarks/bench_train.py`: the trainer's own step (bf16 autocast, fused AdamW) on synthetic rows of "
        "fixed length, MFU against the bf16 dense peak the benchmark names (`H100_BF16_PEAK`, the same "
        "for both cards). A `–` is a setting the row does not record (rows from before the option "
        "existed). What else ran beside each measurement is in its folder's README.",
        "",
    )
    header = ["config", "params (M)", "batch x tokens", "compiled", "dropout", "residual", "attention",
              "tokens/s", "MFU", "source"]
    for card in sorted(by_card):
        page.add(f"#### {card}", "")
        page.add(*table(header, [row for _, row in sorted(by_card[card], key=lambda kr: kr[0])]))


# ---------------------------------------------------------------- texture model


def texture_model(page: Page) -> None:
    config_path = TEXTURE / "config.json"
    config, src = load(config_path), page.cite(config_path)
    c = config["config"]
    parts = config["parts"]
    rows = [[f"parameters, {name}", f"{part['parameters']:,}", src] for name, part in parts.items()]
    rows.append(["parameters in all", f"{sum(p['parameters'] for p in parts.values()):,}", src])
    rows.append(["resolution / latent channels / DDIM steps / guidance",
                 f"{c['resolution']} / {c['latent_channels']} / {c['sample_steps']} / {scale(c['guidance'])}", src])
    rows += [[f"training, {stage} (its last run)",
              f"{s['steps']:,} steps in {num(s['seconds'])} s on {s['hardware']}", src]
             for stage, s in config["trained"].items() if "steps" in s]
    page.add("## Texture model (`models/texture-small`)", "", "### The model", "")
    page.add(*table(["", "value", "source"], rows))
    page.add("The U-Net was warm-started from earlier runs; `models/texture-small/model_card.md` has "
             "every run.", "")


def texture_quality(page: Page) -> None:
    path = TEXTURE / "metrics.json"
    m, src = load(path), page.cite(path)
    adh, tile, rec = m["adherence"], m["tileability"], m["reconstruction"]
    gen, seams = adh["generated"], tile["generated"]["all"]

    def both(a: dict) -> str:
        return f"{pct(a['family_accuracy'])} / {pct(a['colour_accuracy'])} ({a['count']})"

    rows = [[f"prompt adherence of generated maps, family / colour (prompts), guidance {scale(adh['guidance'])}",
             both(gen), src]]
    rows += [[f"the same at guidance {scale(g)}", both(a), src] for g, a in adh["by_guidance"].items()]
    rows += [
        ["judge on VAE reconstructions, family / colour (materials): the ceiling",
         both(adh["judge_on_vae_reconstructions"]), src],
        ["judge on real held-out materials, family / colour (materials)", both(adh["judge_on_real_held_out"]), src],
        ["seam ratio of generated maps, mean of the three maps (share <= 1.1)",
         f"{num(seams['mean'])} ({pct(seams['share_le_1.1'])})", src],
        ["the same model with zero padding (baseline)", num(tile["zero_padded_same_model"]["all"]["mean"]), src],
        ["untiled photo crops, median (baseline)", num(tile["untiled_photo_crops"]["median"]), src],
        ["diffuse PSNR of VAE reconstructions", f"{num(rec['diffuse_psnr_db'])} dB", src],
        ["normal angle / a flat map's",
         f"{num(rec['normal_angle_deg'])}° / {num(rec['normal_angle_flat_map_deg'])}°", src],
        ["roughness MAE / each material's own median",
         f"{num(rec['roughness_mae'])} / {num(rec['roughness_mae_own_median'])}", src],
        ["judged on", m["hardware"]["name"], src],
    ]
    page.add(
        "### Quality",
        "",
        "Seam ratio: wrap-around seam gradient energy over interior gradient energy (1.0 is seamless). "
        "The judge is the project's classifier of the procedural families, trained on a disjoint seed range.",
        "",
    )
    page.add(*table(["", "value", "source"], rows))
    families = [[f, str(a["count"]), pct(a["family_accuracy"]), pct(a["colour_accuracy"]),
                 ", ".join(f"{k} {v}" for k, v in a["seen_as"].items()) or "–"]
                for f, a in gen["by_family"].items()]
    page.add(f"By family, guidance {scale(adh['guidance'])} ({src}):", "")
    page.add(*table(["family", "prompts", "family", "colour", "judged instead"], families))


def texture_speed_rows(page: Page, path: Path, with_model: bool) -> list[list[str]]:
    report, src = load(path), page.cite(path)
    rows = []
    for key in ("cuda", "cpu"):
        if key not in report:
            continue
        run = report[key]
        precisions = run.get("by_precision") or {run.get("precision", "–"): run}
        for precision, r in precisions.items():
            row = [run["device"], precision, f"{report['size']} px, {report['steps']} steps",
                   num(r["s_per_set"]), f"{num(r['seam_ratio']['mean'])} ({r['seam_ratio']['count']})"]
            rows.append(row + ([f"`{run['model']}`"] if with_model else []) + [src])
    return rows


def texture_speed(page: Page) -> None:
    header = ["device", "precision", "set", "s a set", "seam ratio, mean (sets)"]
    shipped = [row for p in SHIPPED_TEXTURE_SPEED for row in texture_speed_rows(page, p, False)]
    page.add(
        "### Speed",
        "",
        "`benchmarks/bench_texture.py`: a set of the three maps from one prompt, DDIM with guidance; the device "
        "is the one each file records.",
        "",
    )
    page.add(*table(header + ["source"], shipped))
    earlier = [path for path in bench_files("texture*.json")
               if path not in SHIPPED_TEXTURE_SPEED and "size" in load(path)]
    rows = [row for p in earlier for row in texture_speed_rows(page, p, True)]
    page.add("Earlier weights (the model folder each run loaded; its folder's README says which weights):", "")
    page.add(*table(header + ["model folder", "source"], rows))


def texture_checkpoints(page: Page) -> None:
    shipped = load(TEXTURE / "metrics.json")
    rows = []
    for path in bench_files("*metrics.json"):
        m = load(path)
        adh = m["adherence"]
        rows.append([
            page.cite(path) + (" (the shipped weights)" if m == shipped else ""), m["hardware"]["name"],
            f"{pct(adh['generated']['family_accuracy'])} / {pct(adh['generated']['colour_accuracy'])}",
            f"{pct(adh['judge_on_vae_reconstructions']['family_accuracy'])}",
            num(m["tileability"]["generated"]["all"]["mean"]), f"{num(m['reconstruction']['diffuse_psnr_db'])} dB",
        ])
    page.add("### Every judged checkpoint under docs/benchmarks", "")
    page.add(*table(["metrics", "judged on", "family / colour", "VAE ceiling, family", "seam ratio",
                     "diffuse PSNR"], rows))


# ---------------------------------------------------------------- drape


def card_of(card: Path) -> str:
    """The card a ``card.txt`` names (its last line: ``nvidia-smi``'s name, driver, memory)."""
    return card.read_text().strip().splitlines()[-1].split(",")[0].strip()


def drape_summary(page: Page, path: Path, report: dict) -> list[str]:
    """One row of a drape report: the card, the settings, how many garments passed, the seconds."""
    cats = report["categories"]
    garments = sum(c["garments"] for c in cats)
    passed = sum(round(c["garments"] * c["success"]) for c in cats)
    mean_s = sum(c["mean_s"] * c["garments"] for c in cats) / garments
    card = path.parent / "card.txt"
    return [page.cite(card, card_of(card)) if card.exists() else "–", report["args"]["workers"],
            f"{report['args']['edge_cm']} cm", str(len(cats)), f"{passed} / {garments} ({pct(passed / garments)})",
            num(mean_s), num(max(c["max_s"] for c in cats)), num(report["wall"]), page.cite(path)]


def drape(page: Page) -> None:
    reports = [(path, load(path)) for path in bench_files("drape_*.json")]
    page.add(
        "## Drape",
        "",
        "`benchmarks/bench_drape.py`: library garments draped with the newton VBD cloth, each judged by the "
        "physical gates (seam gap, body penetration, stretch, self-collision), one retry with safer "
        "settings. The CPU run's figures exist only as markdown tables: "
        f"{page.cite(BENCH / 'drape-cpu.md')}.",
        "",
        "CUDA runs. Their rows name the device only as `cuda:0`; the card is the one `card.txt` in the same "
        "folder names. Seconds are per garment and per process, the first (compiling) drape included.",
        "",
    )
    header = ["card", "processes", "mesh edge", "categories", "passed", "mean s", "max s", "wall s", "source"]
    page.add(*table(header, [drape_summary(page, path, report) for path, report in reports]))
    path, largest = max(reports, key=lambda pr: sum(c["garments"] for c in pr[1]["categories"]))
    per_cat = [[c["category"], f"{round(c['garments'] * c['success'])} / {c['garments']}", num(c["mean_s"], 2),
                num(c["max_s"], 2), f"{c['particles']:,.0f}"] for c in largest["categories"]]
    page.add(f"Per category, {page.cite(path)}:", "")
    page.add(*table(["category", "passed", "mean s", "max s", "particles"], per_cat))


def generated_drapes(page: Page) -> None:
    """Drapes of SewingGPT's own patterns (``bench_drape.py --generated N``): success per category."""
    reports = [(path, load(path)) for path in bench_files("drape-generated-*.json")]
    if not reports:
        return
    page.add(
        "### Generated garments",
        "",
        "`benchmarks/bench_drape.py --generated N`: N patterns a category drawn by the shipped SewingGPT from "
        "`benchmarks/generated_prompts.json`, the first pattern of each draped (one retry with safer settings, "
        "no resampling), after the garment chain's fit unless the run says `no_fit`. Seconds are the run's wall "
        "over its garments.",
        "",
    )
    names = [c["category"] for c in reports[-1][1]["categories"]]
    rows = []
    for path, r in reports:
        cats = {c["category"]: c for c in r["categories"]}
        n = sum(c["garments"] for c in cats.values())
        ok = sum(round(c["garments"] * c["success"]) for c in cats.values())
        card = path.parent / "card.txt"
        device = page.cite(card, card_of(card)) if card.exists() else f"CPU, {r.get('cpu_count', '?')} cores"
        fit = "no" if str(r["args"].get("no_fit", "True")) == "True" else "yes"  # runs before the fit: none
        rows.append([device, r["args"]["workers"], fit, f"{ok} / {n} ({pct(ok / n)})", num(r["wall"] / n)]
                    + [pct(cats[k]["success"]) if k in cats else "–" for k in names] + [page.cite(path)])
    page.add(*table(["device", "processes", "fit", "passed", "s / garment", *names, "source"], rows))


# ---------------------------------------------------------------- garments


def garment_row(page: Page, path: Path, r: dict) -> list[str]:
    """One row of a garment benchmark: the device, the baseline, the cold garment, the bulk run, the ratios."""
    base, cold, bulk = r.get("baseline"), r["garment"], r["bulk"]
    share = ", ".join(f"{stage} {pct(v)}" for stage, v in bulk["stage_share"].items())
    ratios = r.get("ratios", {})
    return [r["device_name"], num(base["seconds"]) if base else "–", f"{num(cold['seconds'])} ({cold['status']})",
            f"{bulk['garments']} x {bulk['workers']} workers", num(bulk["seconds_per_garment"]),
            num(bulk["garments_per_hour"]), f"{bulk['ok']} / {bulk['garments']}", num(bulk["attempts_mean"]), share,
            " / ".join(num(ratios[k]) for k in ("garment_vs_baseline", "bulk_vs_baseline")) if ratios else "–",
            page.cite(path)]


def garments(page: Page) -> None:
    reports = [(path, load(path)) for path in bench_files("garment-*.json")]
    if not reports:
        return
    page.add(
        "## Garments",
        "",
        "`benchmarks/bench_garment.py`: one prompt to a finished garment (pattern, drape, PBR maps, GLB, "
        "previews). The baseline is the three separate commands of before (`pattern`, `texture`, `drape`, each "
        "a fresh process) for one garment; then one cold `dresscode garment`, and a bulk `dresscode generate` "
        "whose start-up is paid once per worker. Seconds are wall seconds; a garment whose drape fails takes "
        "the next pattern (up to 4). Ratios: baseline seconds over cold garment seconds / over bulk seconds per "
        "garment.",
        "",
    )
    header = ["device", "baseline s", "cold garment s", "bulk", "bulk s/garment", "garments/hour", "ok",
              "attempts", "share of stage seconds", "speed-up", "source"]
    page.add(*table(header, [garment_row(page, path, r) for path, r in reports]))


def ray_scale(page: Page) -> None:
    reports = [(path, load(path)) for path in bench_files("scale-*.json")]
    if not reports:
        return
    page.add(
        "## Scale-out on Ray",
        "",
        "`benchmarks/scale.py`: the same bulk drape (library garments, default settings, CPU) through the drape "
        "flow on its local runner (one garment at a time) and on a local Ray cluster through prefect-ray's "
        "RayTaskRunner (one task per CPU slot), in one run. Overhead per task: (wall seconds x slots - the drape "
        "seconds the garments report) / garments. Ratio: garments/hour on Ray over the local runner's.",
        "",
    )
    rows = []
    for path, r in reports:
        src = page.cite(path)
        machine = f"{r['machine']['cpus']}-core {r['machine']['processor']}"
        for name in ("local", "ray"):
            m = r[name]
            rows.append([machine, name, str(m["slots"]), str(m["garments"]), num(m["wall_s"]),
                         num(m["garments_per_hour"]), num(m["drape_s_mean"]), num(m["overhead_per_task_s"]),
                         num(r["ray_over_local_garments_per_hour"]) if name == "ray" else "1",
                         "yes" if r["same_manifest"] else "no", src])
    page.add(*table(["machine", "runner", "slots", "garments", "wall s", "garments/hour", "drape s / garment",
                     "overhead s / task", "ratio", "same manifest", "source"], rows))


# ---------------------------------------------------------------- other measurements


def other(page: Page) -> None:
    page.add("## Other measurements", "")
    for path in bench_files("residual-cpu-*.json"):
        r, src = load(path), page.cite(path)
        rows = [[dtype, num(run["seconds"]), num(run["train_loss_last5"], 5), num(run["val_loss"], 5), src]
                for dtype, run in r["runs"].items()]
        page.add(f"SewingGPT's residual stream dtype under the CPU's bf16 autocast ({r['machine']}; "
                 f"{r['steps']} steps at batch {r['batch']}; largest gap between the loss curves "
                 f"{r['max_curve_gap']}):", "")
        page.add(*table(["residual", "seconds", "train loss, last 5", "validation loss", "source"], rows))
    for path in bench_files("texture-latent-*.json"):
        r, src = load(path), page.cite(path)
        rows = [[row["preset"], f"1/{row['vae_stride']}", str(row["latent_channels"]), str(row["steps"]),
                 f"{num(row['diffuse_psnr_db'])} dB", pct(row["judge_family"]), pct(row["judge_colour"]),
                 num(row["unet_step_s"]), src] for row in r["rows"]]
        page.add(f"Texture latent candidates, each VAE from scratch on the {r['device']} "
                 "(`benchmarks/bench_texture_latent.py`):", "")
        page.add(*table(["preset", "grid", "latent channels", "VAE steps", "diffuse PSNR", "judge: family",
                         "colour", "U-Net step s", "source"], rows))
    page.add(
        "Ingestion and tokenization throughput: no JSON of those benchmarks is committed; they print "
        "their figures when run (README, Benchmarks).",
        "",
    )


def not_tabulated(page: Page) -> None:
    files = [p for p in bench_files("*.json*") if p not in page.cited]
    if not files:
        return
    page.add("## Benchmark files no table reads", "",
             "Raw rows, or runs their folder's README describes as disturbed:", "")
    page.add(*[f"- {page.cite(p)}" for p in files], "")


def build() -> str:
    page = Page()
    page.add(
        "# Results",
        "",
        "Every figure on this page is read from a JSON file that a trainer, an evaluation or a benchmark "
        "wrote, and names that file. The page is generated: `python docs/make_results.py` writes it and "
        "`python docs/make_results.py --check` (run by `tests/test_results_page.py`) fails when it is stale, "
        "so change the script or the JSON, never the page. How each run was made (command, machine, what "
        "else shared it) is in the model cards and in each benchmark folder's README.",
        "",
    )
    for section in (sewinggpt_model, sewinggpt_heldout, sewinggpt_speed, sewinggpt_mfu, texture_model,
                    texture_quality, texture_speed, texture_checkpoints, drape, generated_drapes, garments, ray_scale, other,
                    not_tabulated):
        section(page)
    return page.text()


def check(text: str) -> int:
    """0 if the committed page equals ``text``; else 1, with a one-line summary on stderr."""
    if not PAGE.exists():
        print(f"docs/RESULTS.md is missing: run {COMMAND}", file=sys.stderr)
        return 1
    old = PAGE.read_text().splitlines()
    new = text.splitlines()
    if old == new:
        return 0
    changed = [op for op in difflib.SequenceMatcher(a=old, b=new, autojunk=False).get_opcodes() if op[0] != "equal"]
    removed = sum(i2 - i1 for _, i1, i2, _, _ in changed)
    added = sum(j2 - j1 for _, _, _, j1, j2 in changed)
    print(f"docs/RESULTS.md is stale: a regeneration removes {removed} and adds {added} lines from line "
          f"{changed[0][1] + 1} on; run {COMMAND}", file=sys.stderr)
    return 1


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if docs/RESULTS.md is stale; write nothing")
    args = parser.parse_args(argv)
    text = build()
    if args.check:
        return check(text)
    PAGE.write_text(text)
    print(f"wrote {PAGE.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
