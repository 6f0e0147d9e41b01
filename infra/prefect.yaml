# Prefect deployments of the DressCode flows (flows/<module>.py:<function>): infra/README.md walks through them.
#
#   infra/create-pools                                                 # the work pools "cpu" and "gpu" (once)
#   prefect --no-prompt deploy --all --prefect-file infra/prefect.yaml  # from the repository root
#   prefect deployment run pipeline/rebuild                            # the nightly rebuild, now
#
# Both need PREFECT_API_URL (the server). CPU stages go to the "cpu" pool, training, generation and draping
# to the "gpu" pool; the *-ray deployments run their flow on a "cpu" worker and their tasks on the Ray cluster
# named by the worker's RAY_ADDRESS (else the one running on the worker's host).
#
# Where things run: there is no pull step here, so `prefect deploy` records the folder it ran from (the
# repository root) as each deployment's working directory, and a worker loads the flows from there (the
# worker images' /app). Every path below is relative to it: outputs go under out/ (ignored by git; in
# compose.yaml the shared data volume is mounted there). None is a "{{ $VAR }}" placeholder: Prefect would
# replace an unset variable with nothing and turn "{{ $DATA }}/datasets" into "/datasets". Parameters
# without a value here (the dataset, tokens or prompts a run works on) are required: a run without them is
# refused by the server, naming the parameter. Another layout passes --param at run time.
name: dresscode
prefect-version: 3.9.0

definitions:
  cpu: &cpu {name: cpu}
  gpu: &gpu {name: gpu}

deployments:
  # --- the dataset side: the nightly rebuild and its stages one by one ---------------------------------
  - name: rebuild
    entrypoint: flows/pipeline.py:pipeline_flow
    description: The nightly dataset rebuild, ingest -> caption -> tokenize of infra/rebuild.toml into out/rebuild.
    parameters:
      config_path: infra/rebuild.toml
      out: out/rebuild
    work_pool: *cpu
    schedules:
      - cron: "0 2 * * *"       # every night at 02:00 UTC
        timezone: UTC
    tags: [rebuild, cpu]

  - name: ingest-library
    entrypoint: flows/ingest.py:ingest_flow
    description: "A dataset of the built-in templates into out/datasets/library (--param config='{\"per_category\": 50}')."
    parameters:
      sources: ["library"]
      out: out/datasets/library
      show_progress: false
    work_pool: *cpu
    tags: [ingest, cpu]

  - name: ingest-path
    entrypoint: flows/ingest.py:ingest_flow
    description: Ingest 2021 template or dataset folders, GarmentCodeData or loose specs (--param sources='["DIR"]').
    parameters:
      out: out/datasets/imported
      show_progress: false
    work_pool: *cpu
    tags: [ingest, cpu]

  - name: caption
    entrypoint: flows/caption.py:caption_flow
    description: Caption a dataset in place (--param dataset=out/datasets/library/VERSION).
    parameters:
      show_progress: false
    work_pool: *cpu
    tags: [caption, cpu]

  - name: tokenize
    entrypoint: flows/tokenize.py:tokenize_flow
    description: Token shards of a captioned dataset into out/tokens (--param dataset=...).
    parameters:
      out: out/tokens
    work_pool: *cpu
    tags: [tokenize, cpu]

  # --- training launches ---------------------------------------------------------------------------------
  - name: train-sewinggpt
    entrypoint: flows/train_sewinggpt.py:train_flow
    description: >-
      Train SewingGPT on a tokens version into out/runs/sewinggpt (--param tokens_dir=out/tokens/VERSION;
      --param config='{"preset": "small", "minutes": 30}'; nproc > 1 trains with DDP).
    parameters:
      out: out/runs/sewinggpt
      config: {preset: small, minutes: 8}
      nproc: 1
    work_pool: *gpu
    tags: [train, gpu]

  - name: train-texture
    entrypoint: flows/train_texture.py:train_texture_flow
    description: Train the texture model's stages into out/runs/texture.
    parameters:
      run_dir: out/runs/texture
    work_pool: *gpu
    tags: [train, gpu]

  # --- bulk generation and draping, on demand --------------------------------------------------------------
  - name: library
    entrypoint: flows/library.py:library_flow
    description: A garment library (pattern, drape, maps, GLB, previews, gallery) from a prompts file into out/library.
    parameters:
      out: out/library
      count: 1
      show_progress: false
    work_pool: *gpu
    tags: [library, gpu]

  - name: generate
    entrypoint: flows/generate.py:generate_flow
    description: Sewing patterns only, in batches, from a prompts file into out/patterns (--param prompts=FILE).
    parameters:
      out: out/patterns
      show_progress: false
    work_pool: *gpu
    tags: [generate, gpu]

  - name: drape
    entrypoint: flows/drape.py:drape_flow
    description: Drape a pattern file, a dataset or a generate output into out/draped (--param source=...).
    parameters:
      out: out/draped
      show_progress: false
    work_pool: *gpu
    tags: [drape, gpu]

  # --- the same on a Ray cluster (the flow run is light: it plans and collects; the tasks run on Ray) ---------
  - name: library-ray
    entrypoint: flows/on_ray.py:library_on_ray
    description: The garment library with one Ray task per garment (a GPU each where the cluster has GPUs).
    parameters:
      out: out/library
      count: 1
      show_progress: false
    work_pool: *cpu
    tags: [library, ray]

  - name: generate-ray
    entrypoint: flows/on_ray.py:generate_on_ray
    description: Sewing patterns with one Ray task per chunk (a GPU each on CUDA runs).
    parameters:
      out: out/patterns
      show_progress: false
    work_pool: *cpu
    tags: [generate, ray]

  - name: drape-ray
    entrypoint: flows/on_ray.py:drape_on_ray
    description: Draping with one Ray task per garment (a GPU each where the cluster has GPUs, else one per CPU core).
    parameters:
      out: out/draped
      show_progress: false
    work_pool: *cpu
    tags: [drape, ray]

  # --- the whole DAG from a config file ----------------------------------------------------------------------
  - name: pipeline
    entrypoint: flows/pipeline.py:pipeline_flow
    description: The stages of a pipeline config (--param config_path=docs/examples/pipeline-small.toml) into out/pipeline.
    parameters:
      out: out/pipeline
    work_pool: *gpu
    tags: [pipeline, gpu]
