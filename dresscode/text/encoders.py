"""The text-encoder contract and the machinery shared by the transformers-backed encoders.

A text encoder turns captions into what SewingGPT and the texture model condition on:

- ``states (B, L, d)``: the token states (last hidden layer), zero-padded to the longest caption;
  the cross-attention keys/values.
- ``mask (B, L) bool``: True on real tokens (special tokens included), False on padding.
- ``pooled (B, d_pooled)``: one sentence vector per caption (each encoder documents which one).

Encoders are frozen: every forward runs in ``torch.inference_mode()`` on a model in ``eval()``.
The outputs are written into ordinary tensors allocated outside inference mode, so that a trainer can
feed them to its trainable projection (an inference tensor cannot be saved for backward).

Loaded models are cached per (encoder class, weights path, device, dtype): any number of encoder
objects (one per task, thread, caller) share one copy of the weights. Each cache entry keeps a lock
around its tokenizer, because a fast tokenizer's truncation/padding state is mutated per call and
concurrent calls from threads fail ("Already borrowed").

transformers is imported lazily, only when an encoder is built; ``import dresscode.text`` is cheap.
"""

from __future__ import annotations

import hashlib
import logging
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Protocol, runtime_checkable

import torch

from dresscode.errors import DressCodeError

logger = logging.getLogger(__name__)

DEFAULT_BATCH_SIZE = 64


class TextEncoderError(DressCodeError):
    """A text encoder cannot be built or used: weights missing, a bad directory, bad input."""


@dataclass(frozen=True)
class TextEncoding:
    """The encoder's output for B captions (rows in input order).

    states: (B, L, d) float32, token states, zeros past each caption's end
    mask:   (B, L) bool, True = real token
    pooled: (B, d_pooled) float32, the sentence vector
    """

    states: torch.Tensor
    mask: torch.Tensor
    pooled: torch.Tensor

    def __post_init__(self):
        b, length = self.mask.shape
        if self.states.shape[:2] != (b, length) or self.pooled.shape[0] != b:
            raise TextEncoderError(f"inconsistent TextEncoding shapes: states {tuple(self.states.shape)}, "
                                   f"mask {tuple(self.mask.shape)}, pooled {tuple(self.pooled.shape)}")

    def __len__(self) -> int:
        return self.mask.shape[0]

    @property
    def lengths(self) -> torch.Tensor:
        """(B,) int64: real tokens per caption."""
        return self.mask.sum(dim=1)

    def to(self, device: str | torch.device) -> TextEncoding:
        return TextEncoding(self.states.to(device), self.mask.to(device), self.pooled.to(device))


@runtime_checkable
class TextEncoder(Protocol):
    """What SewingGPT, the texture model and the tokenize flow rely on."""

    name: str                 # registry name: "minilm", "clip"
    dim: int                  # width d of the token states
    pooled_dim: int           # width of the pooled sentence vector (= dim unless a projection exists)
    max_length: int           # tokens per caption, special tokens included; longer ones are truncated
    device: torch.device

    def encode(self, texts: Sequence[str], *, batch_size: int = DEFAULT_BATCH_SIZE) -> TextEncoding: ...

    def encode_pooled(self, texts: Sequence[str], *, batch_size: int = DEFAULT_BATCH_SIZE) -> torch.Tensor: ...

    def to(self, device: str | torch.device) -> TextEncoder: ...

    def config(self) -> dict[str, Any]: ...


# ---------------------------------------------------------------------------------------------
# the model cache


@dataclass
class LoadedModel:
    """One cached copy of an encoder's weights on one device, with its tokenizer."""

    model: Any                      # a transformers PreTrainedModel in eval mode
    tokenizer: Any                  # a transformers tokenizer
    lock: threading.Lock            # guards the tokenizer (see the module docstring)
    facts: dict[str, Any]           # what the loader read: dim, pooled_dim, max_length, pad_id ...


_MODELS: dict[tuple[str, str, str, str], LoadedModel] = {}
_MODELS_LOCK = threading.Lock()


def cached_model(kind: str, path: Path, device: torch.device, dtype: torch.dtype,
                 load: Callable[[Path, torch.device, torch.dtype], LoadedModel]) -> LoadedModel:
    """The cached model for (kind, path, device, dtype), loading it with ``load`` on first use."""
    key = (kind, str(path), str(device), str(dtype))
    with _MODELS_LOCK:        # held while loading: two threads asking at once load once
        entry = _MODELS.get(key)
        if entry is None:
            entry = _MODELS[key] = load(path, device, dtype)
        return entry


def clear_text_encoder_cache() -> None:
    """Drop every cached model (frees their memory once no encoder refers to them)."""
    with _MODELS_LOCK:
        _MODELS.clear()


def canonical_device(device: str | torch.device) -> torch.device:
    """``"cuda"`` -> ``cuda:<current>`` so that one GPU has one cache key."""
    device = torch.device(device)
    if device.type == "cuda" and device.index is None:
        if not torch.cuda.is_available():
            raise TextEncoderError(f"device {device} requested but CUDA is not available")
        device = torch.device("cuda", torch.cuda.current_device())
    return device


def import_transformers():
    """The transformers module, or a TextEncoderError saying how to install it. Its per-load progress
    bar ("Loading weights", a line per model and worker process) is turned off: a load takes a second."""
    try:
        import transformers
    except ImportError as err:
        raise TextEncoderError("the text encoders need transformers and safetensors "
                               "(pip install transformers safetensors)") from err
    transformers.utils.logging.disable_progress_bar()
    return transformers


def check_loading_info(info: dict, path: Path, *, allowed_unexpected: Callable[[str], bool]) -> None:
    """Refuse weights that leave part of the model randomly initialised (transformers only warns)."""
    missing = sorted(info.get("missing_keys") or ())
    mismatched = sorted(str(k) for k in (info.get("mismatched_keys") or ()))
    unexpected = sorted(k for k in (info.get("unexpected_keys") or ()) if not allowed_unexpected(k))
    problems = [f"{label} {', '.join(keys[:5])}{' ...' if len(keys) > 5 else ''}"
                for label, keys in (("missing weights", missing), ("mismatched weights", mismatched),
                                    ("unexpected weights", unexpected)) if keys]
    if problems:
        raise TextEncoderError(f"{path}: the weights do not fit the model: {'; '.join(problems)}")


_HASHES: dict[tuple, str] = {}


def weights_sha256(path: Path) -> str:
    """sha256 over the directory's ``*.safetensors`` files (sorted by name), cached by size+mtime."""
    files = sorted(path.glob("*.safetensors"))
    key = tuple((f.name, f.stat().st_size, f.stat().st_mtime_ns) for f in files) + (str(path),)
    if key not in _HASHES:
        digest = hashlib.sha256()
        for file in files:
            with open(file, "rb") as handle:
                for block in iter(lambda: handle.read(1 << 20), b""):
                    digest.update(block)
        _HASHES[key] = digest.hexdigest()
    return _HASHES[key]


def weights_fingerprint(folder: str | Path) -> str:
    """sha256 over a model folder's tensors rounded to fp16, by name: the same for weights and their fp16 copy."""
    from safetensors.torch import load_file

    digest = hashlib.sha256()
    for file in sorted(Path(folder).glob("*.safetensors")):
        tensors = load_file(str(file))
        for name in sorted(tensors):
            digest.update(name.encode())
            # every tensor as fp16, integer buffers (position ids) too: a copy converted wholesale matches
            digest.update(tensors[name].to(torch.float16).contiguous().numpy().tobytes())
    return digest.hexdigest()


def check_texts(texts: Sequence[str]) -> list[str]:
    if isinstance(texts, str):
        raise TextEncoderError("encode takes a list of strings, got one str (wrap it: [text])")
    texts = list(texts)
    for i, text in enumerate(texts):
        if not isinstance(text, str):
            raise TextEncoderError(f"text {i} is a {type(text).__name__}, not a str")
    return texts


# ---------------------------------------------------------------------------------------------
# the shared encoder


class HFTextEncoder:
    """Tokenize, batch by length, run the frozen model, scatter the rows back into input order.

    Subclasses set ``name`` and implement ``_load`` (a LoadedModel whose facts hold dim, pooled_dim,
    max_length, pad_id; ``_cache_kind`` names the variant it loads), ``_forward`` (one padded batch
    -> token states, pooled vectors) and ``config``. ``to(device)`` moves the encoder in place (like
    ``nn.Module.to``) and returns it.
    """

    name: ClassVar[str]

    def __init__(self, path: Path, *, device: str | torch.device = "cpu", dtype: torch.dtype = torch.float32):
        self.path = Path(path).resolve()
        self.dtype = dtype
        self.to(device)

    # -- subclass hooks ------------------------------------------------------------------------
    def _load(self, path: Path, device: torch.device, dtype: torch.dtype) -> LoadedModel:
        """Load the weights (called once per cache key; must not depend on state outside the key)."""
        raise NotImplementedError

    def _cache_kind(self) -> str:
        """The model-variant part of the cache key."""
        return type(self).__name__

    def _forward(self, input_ids: torch.Tensor, attention_mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(b, l) int64, (b, l) int64 -> states (b, l, dim), pooled (b, pooled_dim)."""
        raise NotImplementedError

    def config(self) -> dict[str, Any]:
        raise NotImplementedError

    # -- public --------------------------------------------------------------------------------
    def to(self, device: str | torch.device) -> HFTextEncoder:
        device = canonical_device(device)
        self._loaded = cached_model(self._cache_kind(), self.path, device, self.dtype, self._load)
        self.device = device
        facts = self._loaded.facts
        self.dim, self.pooled_dim, self.max_length = facts["dim"], facts["pooled_dim"], facts["max_length"]
        return self

    def encode(self, texts: Sequence[str], *, batch_size: int = DEFAULT_BATCH_SIZE) -> TextEncoding:
        """Token states, mask and pooled vectors of ``texts`` (rows in input order)."""
        ids = self._tokenize(check_texts(texts))
        count, width = len(ids), max((len(x) for x in ids), default=0)
        states = torch.zeros((count, width, self.dim), dtype=torch.float32, device=self.device)
        mask = torch.zeros((count, width), dtype=torch.bool, device=self.device)
        pooled = torch.zeros((count, self.pooled_dim), dtype=torch.float32, device=self.device)
        for rows, input_ids, attention in self._batches(ids, batch_size):
            batch_states, batch_pooled = self._run(input_ids, attention)
            length = input_ids.shape[1]
            states[rows, :length] = batch_states.float() * attention.unsqueeze(-1)  # zero the padding
            mask[rows, :length] = attention.bool()
            pooled[rows] = batch_pooled.float()
        return TextEncoding(states, mask, pooled)

    def encode_pooled(self, texts: Sequence[str], *, batch_size: int = DEFAULT_BATCH_SIZE) -> torch.Tensor:
        """(B, pooled_dim) float32: only the sentence vectors (no (B, L, d) buffer; for bulk use)."""
        ids = self._tokenize(check_texts(texts))
        pooled = torch.zeros((len(ids), self.pooled_dim), dtype=torch.float32, device=self.device)
        for rows, input_ids, attention in self._batches(ids, batch_size):
            pooled[rows] = self._run(input_ids, attention)[1].float()
        return pooled

    def __repr__(self) -> str:
        return (f"{type(self).__name__}(path={str(self.path)!r}, device={str(self.device)!r}, dim={self.dim}, "
                f"pooled_dim={self.pooled_dim}, max_length={self.max_length})")

    # -- internals -----------------------------------------------------------------------------
    def _tokenize(self, texts: list[str]) -> list[list[int]]:
        if not texts:
            return []
        with self._loaded.lock:
            encoded = self._loaded.tokenizer(texts, add_special_tokens=True, truncation=True,
                                             max_length=self.max_length, padding=False,
                                             return_attention_mask=False)
        ids = [list(x) for x in encoded["input_ids"]]
        at_limit = sum(len(x) >= self.max_length for x in ids)
        if at_limit:
            logger.warning("%s: %d of %d texts reached %d tokens and were truncated",
                           self.name, at_limit, len(ids), self.max_length)
        return ids

    def _batches(self, ids: list[list[int]], batch_size: int):
        """Yield (rows (b,) int64, input_ids (b, l), attention_mask (b, l)) on the encoder's device.

        Longest first (a deterministic order: length, then input position), so that captions of
        similar length share a batch (little padding) and peak memory shows in the first batch.
        """
        if not isinstance(batch_size, int) or batch_size < 1:
            raise TextEncoderError(f"batch_size must be a positive int, got {batch_size!r}")
        pad_id = self._loaded.facts["pad_id"]
        order = sorted(range(len(ids)), key=lambda i: (-len(ids[i]), i))
        for start in range(0, len(order), batch_size):
            rows = order[start:start + batch_size]
            length = len(ids[rows[0]])
            input_ids = torch.full((len(rows), length), pad_id, dtype=torch.long)    # (b, l)
            attention = torch.zeros((len(rows), length), dtype=torch.long)          # (b, l)
            for j, i in enumerate(rows):
                input_ids[j, :len(ids[i])] = torch.tensor(ids[i], dtype=torch.long)
                attention[j, :len(ids[i])] = 1
            yield (torch.tensor(rows, dtype=torch.long, device=self.device),
                   input_ids.to(self.device), attention.to(self.device))

    def _run(self, input_ids: torch.Tensor, attention: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        with torch.inference_mode():
            return self._forward(input_ids, attention)
