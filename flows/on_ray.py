"""The flows that fan out over a Ray cluster, as deployments run them (infra/prefect.yaml: the *-ray ones).

The same flows as ``flows/library.py``, ``flows/generate.py`` and ``flows/drape.py`` (same names, same
parameters, same outputs), with prefect-ray's task runner on the cluster named by ``$RAY_ADDRESS`` on the
worker (infra/compose.yaml sets it), else the one running on the worker's host. A run that finds no
cluster fails as it starts, naming the address. The command line does the same with ``--ray``.
"""

from __future__ import annotations

from dresscode_flows.drape import drape_flow
from dresscode_flows.generate import generate_flow
from dresscode_flows.library import library_flow
from dresscode_flows.scale import deployment_address, ray_runner

library_on_ray = library_flow.with_options(task_runner=ray_runner(deployment_address()))
generate_on_ray = generate_flow.with_options(task_runner=ray_runner(deployment_address()))
drape_on_ray = drape_flow.with_options(task_runner=ray_runner(deployment_address()))
