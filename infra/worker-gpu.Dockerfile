# The GPU worker: the project with a CUDA build of torch, on NVIDIA's CUDA runtime image.
#
#   docker build -f infra/worker-gpu.Dockerfile -t dresscode-worker-gpu .      (from the repository root)
#
# torch's CUDA wheels bring their own CUDA libraries; the host needs an NVIDIA driver recent enough for the CUDA
# version they report (`python -c "import torch; print(torch.version.cuda)"` in the image) and the NVIDIA
# Container Toolkit. Pick another CUDA build with TORCH_INDEX (e.g. https://download.pytorch.org/whl/cu128).
# The install order is the Makefile's: system libraries, torch, everything else constrained to it, pyrender
# without its dependencies.
ARG CUDA_IMAGE=nvidia/cuda:12.8.1-runtime-ubuntu24.04
FROM ${CUDA_IMAGE}

ENV PYTHONUNBUFFERED=1 PIP_NO_CACHE_DIR=1 PIP_DISABLE_PIP_VERSION_CHECK=1 \
    DEBIAN_FRONTEND=noninteractive \
    PYOPENGL_PLATFORM=egl \
    NVIDIA_DRIVER_CAPABILITIES=compute,utility,graphics \
    PATH=/opt/venv/bin:$PATH
# PYOPENGL_PLATFORM=egl and the driver's graphics capability: the renderer draws through the GPU's EGL

# Python (Ubuntu 24.04: 3.12, in a virtual environment) and headless GL: the script `make setup` runs.
COPY infra/system-deps.sh /tmp/system-deps.sh
RUN apt-get update -q \
 && apt-get install -y -q --no-install-recommends python3 python3-venv \
 && bash /tmp/system-deps.sh \
 && rm -rf /var/lib/apt/lists/* /tmp/system-deps.sh \
 && python3 -m venv /opt/venv \
 && pip install --upgrade pip

# torch's CUDA build (the Linux wheels on PyPI are CUDA builds), and a constraint file holding later installs to it.
ARG TORCH_VERSION=2.13.0
ARG TORCH_INDEX=https://pypi.org/simple
RUN pip install "torch==${TORCH_VERSION}" --index-url "${TORCH_INDEX}" \
 && python -c "import torch; print('torch==' + torch.__version__.split('+')[0])" > /etc/torch-constraint.txt \
 && python -c "import torch, sys; sys.exit(None if torch.version.cuda else 'expected a CUDA build of torch, got ' + torch.__version__)"

# The project (editable: /app is the checkout the Prefect deployments run from), with the Ray extra, then the
# renderer's packages; pyrender 0.1.45 --no-deps (requirements-render.txt says why).
WORKDIR /app
COPY . /app
RUN pip install -c /etc/torch-constraint.txt -e ".[ray]" \
 && pip install -c /etc/torch-constraint.txt -r requirements-render.txt \
 && pip install --no-deps pyrender==0.1.45

CMD ["prefect", "worker", "start", "--pool", "gpu", "--type", "process"]
