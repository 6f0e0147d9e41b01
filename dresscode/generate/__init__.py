"""Bulk generation of sewing patterns with SewingGPT: a prompts file -> a library of patterns.

    from dresscode.generate.config import GenerateConfig
    from dresscode.generate.library import generate_library

    summary = generate_library("prompts.txt", "out/lib", GenerateConfig(samples_per_prompt=8,
                               devices=("cuda:0", "cuda:1")), model="RUN/model")

Modules, in dependency order: ``config`` (GenerateConfig), ``prompts`` (text / JSONL prompt files),
``plan`` (samples, seeds, chunks, OUT/plan.json), ``chunk`` (one chunk: its files and record),
``workers`` (one process per device), ``library`` (the run; manifest, summary, contact sheet),
``cli`` (``dresscode generate``). No Prefect here: ``flows/generate.py`` sequences the same steps.

Nothing is imported here, so that building the ``dresscode`` command line stays fast.
"""
