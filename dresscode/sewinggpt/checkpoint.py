"""SewingGPT checkpoints: safetensors only (never pickle), with the facts needed to use them.

A model folder (what ``dresscode pattern --model DIR`` reads, and what ships in ``models/``)::

    config.json        {"format", "token_format", "model": SewingGPTConfig, "text_encoder": encoder.config(),
                        "dtype", "param_count", "created"}
    model.safetensors  the weights (a tied output head is stored once, as the value embedding)
    stats.json         the normalisation statistics of the token shards it was trained on
    model_card.md      data, steps, metrics, hardware, time

A resume folder (``RUN/resume/``) holds the fp32 weights, the AdamW moments (tensors in
``optimizer.safetensors``, hyper-parameters in ``optimizer.json``) and the trainer's ``state.json``.

Folders are written atomically: into a temp folder beside the target, then swapped in by two
renames; a run killed between the renames leaves ``<name>.old-*``, which :func:`resolve_dir` uses,
and one killed before them a ``.tmp-<name>.*`` folder, which :func:`sweep_interrupted` removes.

Reading never trusts a file: a folder that is incomplete, truncated, of another format or another
architecture fails with one :class:`CheckpointError` naming the file, before any weights are used
(:func:`check_model_dir` reads only the safetensors header; nothing here ever unpickles).

The text encoder's weights are not saved (it is frozen and ships on its own); its ``config()`` is, so
that :func:`build_text_encoder` rebuilds the same one (and refuses a different one).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import shutil
import tempfile
import time
import zlib
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from dresscode.data.atomic import atomic_write_text
from dresscode.errors import DressCodeError
from dresscode.sewinggpt.model import SewingGPT, SewingGPTConfig
from dresscode.text.encoders import TextEncoderError, weights_fingerprint
from dresscode.tokens.format import TOKEN_FORMAT_VERSION
from dresscode.tokens.stats import NormStats

CHECKPOINT_FORMAT = "dresscode-sewinggpt/1"
DTYPES = {"float32": torch.float32, "float16": torch.float16, "bfloat16": torch.bfloat16}


class CheckpointError(DressCodeError, ValueError):
    """A checkpoint folder that is missing, incomplete, or made for another token format."""


# --- atomic folders ------------------------------------------------------------------------------


@contextlib.contextmanager
def atomic_dir(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temp folder; on success it replaces ``path`` (the old one is removed after the swap)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".tmp-{path.name}.", dir=path.parent))
    try:
        yield tmp
        tmp.chmod(0o755)  # mkdtemp makes 0700 folders; a model folder is for sharing
        for f in tmp.iterdir():
            f.chmod(0o644)
        old = None
        if path.exists():
            old = path.with_name(f"{path.name}.old-{os.getpid()}-{time.time_ns()}")
            os.replace(path, old)
        os.replace(tmp, path)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


def resolve_dir(path: str | os.PathLike) -> Path | None:
    """``path`` if it exists, else the newest ``<name>.old-*`` a killed swap left, else None."""
    path = Path(path)
    if path.is_dir():
        return path
    olds = sorted(path.parent.glob(f"{path.name}.old-*"), key=lambda p: p.stat().st_mtime)
    return olds[-1] if olds else None


def sweep_interrupted(folder: str | os.PathLike) -> list[str]:
    """Remove what writes killed before their last rename left in ``folder``: ``.tmp-*`` files and folders,
    and ``<name>.old-*`` folders whose ``<name>`` is in place again (a swap that finished). Call it before a
    run writes to the folder; returns the names removed."""
    folder = Path(folder)
    removed = []
    for entry in sorted(folder.glob(".tmp-*")) + sorted(folder.glob("*.old-*")):
        if ".old-" in entry.name and not (folder / entry.name.split(".old-")[0]).is_dir():
            continue  # the only copy a swap killed half-way left: resolve_dir reads it
        if entry.is_dir():
            shutil.rmtree(entry)
        else:
            entry.unlink()
        removed.append(entry.name)
    return removed


def _write_json(path: Path, data: Any) -> None:
    atomic_write_text(path, json.dumps(data, indent=1, default=str) + "\n")


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise CheckpointError(f"{path.parent}: incomplete checkpoint folder (no {path.name})") from None
    except (OSError, ValueError) as err:  # ValueError: not UTF-8, not JSON
        raise CheckpointError(f"{path}: unreadable ({type(err).__name__}: {err})") from None


def read_tensors(path: Path) -> dict[str, torch.Tensor]:
    """All tensors of a safetensors file (on the CPU); a file that is not one fails naming it."""
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    if not path.is_file():
        raise CheckpointError(f"{path.parent}: incomplete checkpoint folder (no {path.name})")
    try:
        return load_file(str(path))
    except (SafetensorError, OSError, ValueError) as err:
        raise CheckpointError(f"{path}: not a readable safetensors file ({err})") from None


def tensor_shapes(path: Path) -> dict[str, tuple[int, ...]]:
    """Name -> shape from a safetensors file's header alone (no weights read); fails naming the file."""
    from safetensors import SafetensorError, safe_open

    if not path.is_file():
        raise CheckpointError(f"{path.parent}: incomplete checkpoint folder (no {path.name})")
    try:
        with safe_open(str(path), framework="pt") as handle:
            return {name: tuple(handle.get_slice(name).get_shape()) for name in handle.keys()}
    except (SafetensorError, OSError, ValueError) as err:
        raise CheckpointError(f"{path}: not a readable safetensors file ({err})") from None


# --- model folders -------------------------------------------------------------------------------


def model_tensors(model: SewingGPT, dtype: torch.dtype | None = None) -> dict[str, torch.Tensor]:
    """state_dict without the tied head (safetensors stores no shared tensors), contiguous, on the CPU."""
    state = model.state_dict()
    if model.config.tie_weights:
        state.pop("head.weight", None)
    out = {}
    for name, t in state.items():
        t = t.detach().to("cpu")
        out[name] = (t.to(dtype) if dtype is not None and t.is_floating_point() else t).contiguous()
    return out


def save_model(path: str | os.PathLike, model: SewingGPT, *, text_encoder: Mapping[str, Any], stats: NormStats,
               dtype: str = "float16", card: str | None = None, extra: Mapping[str, Any] | None = None) -> Path:
    """Write a model folder atomically; ``dtype`` is the stored precision (float16 / bfloat16 / float32)."""
    from safetensors.torch import save_file

    if dtype not in DTYPES:
        raise CheckpointError(f"dtype {dtype!r}: use one of {', '.join(DTYPES)}")
    path = Path(path)
    with atomic_dir(path) as tmp:
        save_file(model_tensors(model, DTYPES[dtype]), str(tmp / "model.safetensors"),
                  metadata={"format": CHECKPOINT_FORMAT, "token_format": TOKEN_FORMAT_VERSION})
        config = {"format": CHECKPOINT_FORMAT, "token_format": TOKEN_FORMAT_VERSION,
                  "model": model.config.to_dict(), "text_encoder": dict(text_encoder), "dtype": dtype,
                  "param_count": model.param_count(), "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                  **dict(extra or {})}
        _write_json(tmp / "config.json", config)
        stats.save(tmp / "stats.json")
        (tmp / "model_card.md").write_text(card or "# SewingGPT\n")
    return path


def read_config(path: str | os.PathLike) -> dict:
    """config.json of a model folder, checked for the checkpoint and token-format versions."""
    path = Path(path)
    file = path / "config.json"
    if not file.is_file():
        raise CheckpointError(f"{path}: not a SewingGPT model folder (no config.json)")
    config = _read_json(file)
    if not isinstance(config, dict):
        raise CheckpointError(f"{file}: not a SewingGPT config (a JSON {type(config).__name__}, not an object)")
    if config.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(f"{file}: checkpoint format {config.get('format')!r}; this code reads {CHECKPOINT_FORMAT!r}")
    if config.get("token_format") != TOKEN_FORMAT_VERSION:
        raise CheckpointError(f"{file}: trained on token format {config.get('token_format')!r}; this code writes "
                              f"{TOKEN_FORMAT_VERSION!r} (retrain, or use the matching dresscode version)")
    return config


def model_config(config: Mapping[str, Any], source: Path) -> SewingGPTConfig:
    """The SewingGPTConfig a model folder's config.json describes (``source``: the file, for errors)."""
    try:
        return SewingGPTConfig.from_dict(dict(config["model"]))
    except (KeyError, TypeError, ValueError) as err:
        raise CheckpointError(f"{source}: 'model' is not a SewingGPT config ({type(err).__name__}: {err})") from None


def expected_shapes(config: SewingGPTConfig, source: Path) -> dict[str, tuple[int, ...]]:
    """Name -> shape of the tensors a model of ``config`` stores (built on the meta device: no memory)."""
    try:
        with torch.device("meta"):
            model = SewingGPT(config)
    except (TypeError, ValueError, RuntimeError, ZeroDivisionError) as err:  # sizes no model can have
        raise CheckpointError(f"{source}: 'model' is not a SewingGPT config ({type(err).__name__}: {err})") from None
    return {name: tuple(t.shape) for name, t in model.state_dict().items()
            if not (config.tie_weights and name == "head.weight")}


def check_model_dir(path: str | os.PathLike) -> dict:
    """A model folder checked without loading its weights; returns config.json's content.

    config.json (format, token format, architecture), model.safetensors' header against that
    architecture (every tensor there, of its shape) and stats.json: any of them missing, truncated,
    of another format or another model fails here with one CheckpointError naming the file."""
    path = Path(path)
    config = read_config(path)
    expected = expected_shapes(model_config(config, path / "config.json"), path / "config.json")
    _check_shapes(tensor_shapes(path / "model.safetensors"), expected, path / "model.safetensors")
    load_stats(path / "stats.json")
    return config


def load_stats(path: Path) -> NormStats:
    """A model folder's stats.json; fails naming it."""
    if not path.is_file():
        raise CheckpointError(f"{path.parent}: incomplete model folder (no {path.name})")
    try:
        return NormStats.from_dict(_read_json(path))
    except (AttributeError, KeyError, TypeError, ValueError) as err:
        raise CheckpointError(f"{path}: not the normalisation statistics of a model ({err})") from None


def _check_shapes(found: Mapping[str, tuple[int, ...]], expected: Mapping[str, tuple[int, ...]], source) -> None:
    missing, unexpected = sorted(set(expected) - set(found)), sorted(set(found) - set(expected))
    if missing or unexpected:
        raise CheckpointError(f"{source}: weights do not fit the config (missing {missing[:4]}, "
                              f"unexpected {unexpected[:4]})")
    wrong = [f"{n} {list(found[n])} (config: {list(expected[n])})" for n in expected if found[n] != expected[n]]
    if wrong:
        raise CheckpointError(f"{source}: weights of another architecture: {', '.join(wrong[:3])}")


@dataclass
class LoadedModel:
    """A model folder in memory: the model in eval mode, its statistics and text-encoder config."""

    model: SewingGPT
    stats: NormStats
    text_encoder: dict[str, Any]
    config: dict[str, Any]
    path: Path


def load_model(path: str | os.PathLike, *, device: str | torch.device = "cpu",
               dtype: torch.dtype = torch.float32) -> LoadedModel:
    """Load a model folder (any stored precision) onto ``device`` in ``dtype``; checks the token format."""
    path = Path(path)
    config = check_model_dir(path)
    if not isinstance(config.get("text_encoder"), dict):
        raise CheckpointError(f"{path / 'config.json'}: no 'text_encoder' object")
    model = SewingGPT(model_config(config, path / "config.json"))
    load_weights(model, read_tensors(path / "model.safetensors"), source=path / "model.safetensors")
    model.to(device=device, dtype=dtype).eval()
    return LoadedModel(model, load_stats(path / "stats.json"), dict(config["text_encoder"]), config, path)


def load_weights(model: SewingGPT, tensors: Mapping[str, torch.Tensor], *, source: Path | str) -> None:
    """Copy ``tensors`` into ``model``; names and shapes must be the model's (``source`` names the file)."""
    _check_shapes({n: tuple(t.shape) for n, t in tensors.items()},
                  {n: tuple(t.shape) for n, t in model_tensors(model).items()}, source)
    with torch.no_grad():
        params = dict(model.named_parameters())
        params.update(dict(model.named_buffers()))
        for name, t in tensors.items():
            params[name].copy_(t.to(params[name].dtype))


# --- resume folders ------------------------------------------------------------------------------


def save_resume(path: str | os.PathLike, model: SewingGPT, optimizer: torch.optim.Optimizer, state: Mapping) -> Path:
    """fp32 weights, AdamW state and the trainer's state, atomically."""
    from safetensors.torch import save_file

    opt = optimizer.state_dict()
    tensors, scalars = {}, {}
    for index, pstate in opt["state"].items():
        for key, value in pstate.items():
            if torch.is_tensor(value):
                tensors[f"{index}.{key}"] = value.detach().to("cpu").contiguous()
            else:
                scalars[f"{index}.{key}"] = value
    with atomic_dir(path) as tmp:
        save_file(model_tensors(model, torch.float32), str(tmp / "model.safetensors"))
        save_file(tensors, str(tmp / "optimizer.safetensors"))
        _write_json(tmp / "optimizer.json", {"param_groups": opt["param_groups"], "scalars": scalars})
        _write_json(tmp / "state.json", dict(state))
    return Path(path)


def load_resume(path: str | os.PathLike, model: SewingGPT, optimizer: torch.optim.Optimizer) -> dict:
    """Restore weights and optimizer from a resume folder; returns the trainer's state."""
    found = resolve_dir(path)
    if found is None:
        raise CheckpointError(f"{path}: nothing to resume from")
    load_weights(model, read_tensors(found / "model.safetensors"), source=found / "model.safetensors")
    tensors = read_tensors(found / "optimizer.safetensors")
    meta, trainer = _read_json(found / "optimizer.json"), _read_json(found / "state.json")
    try:
        state: dict[int, dict] = {}
        for key, value in tensors.items():
            index, name = key.split(".", 1)
            state.setdefault(int(index), {})[name] = value
        for key, value in meta["scalars"].items():
            index, name = key.split(".", 1)
            state.setdefault(int(index), {})[name] = value
        optimizer.load_state_dict({"state": state, "param_groups": meta["param_groups"]})
    except (KeyError, TypeError, ValueError, RuntimeError) as err:
        raise CheckpointError(f"{found}: the optimizer state does not fit this model "
                              f"({type(err).__name__}: {err})") from None
    if not isinstance(trainer, dict) or not isinstance(trainer.get("step"), int):
        raise CheckpointError(f"{found / 'state.json'}: not a trainer state (no integer 'step')")
    return trainer


# --- text encoders -------------------------------------------------------------------------------


class HashingTextEncoder:
    """A tiny, deterministic stand-in text encoder for tests and benchmarks (same protocol as MiniLM).

    Words (lower-cased runs of letters and digits) are hashed (crc32) into a fixed random embedding
    table (from ``seed``); a leading [CLS] row keeps even the empty caption one token long, as a
    BERT tokenizer does. It carries no meaning beyond word identity, which is all a test needs.
    """

    name = "hashing"

    def __init__(self, dim: int = 32, *, vocab: int = 4096, max_length: int = 64, seed: int = 0,
                 device: str | torch.device = "cpu"):
        self.dim = self.pooled_dim = dim
        self.vocab, self.max_length, self.seed = vocab, max_length, seed
        g = torch.Generator().manual_seed(seed)
        self.table = torch.randn(vocab + 1, dim, generator=g)  # row 0: [CLS]
        self.path = None
        self.to(device)

    def to(self, device):
        self.device = torch.device(device)
        self.table = self.table.to(self.device)
        return self

    def _ids(self, text: str) -> list[int]:
        words = re.findall(r"[a-z0-9]+", text.lower())[: self.max_length - 1]
        return [0] + [1 + zlib.crc32(w.encode()) % self.vocab for w in words]

    def encode(self, texts: Sequence[str], *, batch_size: int = 64):
        from dresscode.text.encoders import TextEncoding, check_texts

        ids = [self._ids(t) for t in check_texts(texts)]
        width = max((len(x) for x in ids), default=1)
        index = torch.zeros((len(ids), width), dtype=torch.long)
        mask = torch.zeros((len(ids), width), dtype=torch.bool)
        for i, row in enumerate(ids):
            index[i, :len(row)] = torch.tensor(row)
            mask[i, :len(row)] = True
        index, mask = index.to(self.device), mask.to(self.device)
        states = self.table[index] * mask[..., None]  # (B, L, dim)
        pooled = torch.nn.functional.normalize(states.sum(1) / mask.sum(1, keepdim=True).clamp(min=1), dim=1)
        return TextEncoding(states, mask, pooled)

    def encode_pooled(self, texts: Sequence[str], *, batch_size: int = 64) -> torch.Tensor:
        return self.encode(texts).pooled

    def config(self) -> dict[str, Any]:
        return {"name": self.name, "dim": self.dim, "pooled_dim": self.pooled_dim, "vocab": self.vocab,
                "max_length": self.max_length, "seed": self.seed}


def build_text_encoder(spec: str | Mapping[str, Any], *, device: str | torch.device = "cpu"):
    """A text encoder from a name (``"minilm"``, ``"clip:<dir>"``, ``"hashing"``, ``"hashing:<dim>"``)
    or from the ``config()`` a checkpoint stored (rebuilt and checked by :mod:`dresscode.text`)."""
    if isinstance(spec, str) and spec.partition(":")[0] == "hashing":
        dim = spec.partition(":")[2]
        return HashingTextEncoder(int(dim) if dim else 32, device=device)
    if isinstance(spec, Mapping) and spec.get("name") == "hashing":
        return HashingTextEncoder(spec["dim"], vocab=spec["vocab"], max_length=spec["max_length"],
                                  seed=spec["seed"], device=device)
    from dresscode.text import make_text_encoder

    if isinstance(spec, Mapping):
        spec = _packaged_if_same(dict(spec))
    return make_text_encoder(spec, device=device)


def text_encoder_record(encoder) -> dict[str, Any]:
    """What a checkpoint stores of its text encoder: ``config()``, plus, for MiniLM loaded from a folder
    (a copy carried to a GPU machine, say), the fp16 fingerprint of its weights (:func:`weights_fingerprint`)."""
    config = dict(encoder.config())
    if config.get("name") == "minilm" and config.get("path"):
        config["weights_fp16_sha256"] = weights_fingerprint(config["path"])
    return config


def _packaged_if_same(config: dict) -> dict:
    """A MiniLM config naming a folder that is not here (a copy on the machine that trained the model),
    or none, rebuilds from the packaged weights when they are the recorded ones: the same sha256, or
    the same fp16 fingerprint (the copy was an fp16 conversion of the packaged weights). A config that
    records only the fp16 fingerprint and does not match the packaged weights is refused here."""
    path = config.get("path")
    if config.get("name") != "minilm" or (path and Path(path).is_dir()):
        return config
    from dresscode.text import minilm_weights_path
    from dresscode.text.encoders import weights_sha256

    try:
        packaged = minilm_weights_path()
    except DressCodeError:
        return config
    if config.get("weights_sha256") == weights_sha256(packaged):
        return {**config, "path": None}
    fp16 = config.get("weights_fp16_sha256")
    if fp16 and fp16 == weights_fingerprint(packaged):
        return {**{k: v for k, v in config.items() if k != "weights_sha256"}, "path": None}
    if fp16 and "weights_sha256" not in config:
        raise TextEncoderError(f"text encoder minilm ({config.get('weights')}): the packaged weights' fp16 "
                               f"fingerprint is {weights_fingerprint(packaged)}, the checkpoint's is {fp16}")
    return config


def file_sha256(path: str | os.PathLike) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()
