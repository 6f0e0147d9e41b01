# The CPU worker (also the Ray head and Ray workers of compose.yaml): the project with torch's CPU build.
#
#   docker build -f infra/worker-cpu.Dockerfile -t dresscode-worker-cpu .      (from the repository root)
#
# The install order is the Makefile's: system libraries, then torch, then everything else constrained to
# that torch (so nothing pulls a second, CUDA, build), then pyrender without its dependencies.
FROM python:3.11-slim

ENV PYTHONUNBUFFERED=1 PIP_NO_CACHE_DIR=1 PIP_DISABLE_PIP_VERSION_CHECK=1

# Headless GL for the renderer (Mesa's OSMesa, which dresscode.render picks with no display): the script
# `make setup` runs.
COPY infra/system-deps.sh /tmp/system-deps.sh
RUN bash /tmp/system-deps.sh && rm -rf /var/lib/apt/lists/* /tmp/system-deps.sh

# torch's CPU wheel from the PyTorch CPU index, and a constraint file that holds every later install to it.
ARG TORCH_VERSION=2.13.0
ARG TORCH_INDEX=https://download.pytorch.org/whl/cpu
RUN pip install "torch==${TORCH_VERSION}" --index-url "${TORCH_INDEX}" \
 && python -c "import torch; print('torch==' + torch.__version__.split('+')[0])" > /etc/torch-constraint.txt \
 && python -c "import torch, sys; sys.exit('expected a CPU build of torch, got CUDA ' + torch.version.cuda) if torch.version.cuda else None"

# The project (editable: /app is the checkout the Prefect deployments run from), with the Ray extra, then the
# renderer's packages; pyrender 0.1.45 --no-deps, since its PyOpenGL==3.1.0 pin cannot drive OSMesa
# (requirements-render.txt).
WORKDIR /app
COPY . /app
RUN pip install -c /etc/torch-constraint.txt -e ".[ray]" \
 && pip install -c /etc/torch-constraint.txt -r requirements-render.txt \
 && pip install --no-deps pyrender==0.1.45

CMD ["prefect", "worker", "start", "--pool", "cpu", "--type", "process"]
