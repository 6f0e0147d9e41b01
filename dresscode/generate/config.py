"""The configuration of a bulk generation run (one frozen dataclass, saved in OUT/plan.json)."""

from __future__ import annotations

from dataclasses import dataclass

from dresscode.tokens.format import MAX_PANELS


@dataclass(frozen=True)
class GenerateConfig:
    """How many patterns per prompt, how they are sampled, and how the work is cut and spread.

    What a garment comes out as depends on the model, its prompt, its (prompt index, sample index),
    the seed, the sampling fields and ``batch_size`` (a batch shares one random generator), not on
    ``shard_size``, ``threads`` or how many ``devices`` run it: those only decide where and in which
    pieces it runs. (The device type does count: CUDA samples in bfloat16, the CPU in float32.)
    """

    samples_per_prompt: int = 1        # patterns per prompt where the prompts file gives no count
    seed: int = 0                      # master seed; a batch's seed derives from (seed, prompt index, sample index)
    temperature: float = 0.7           # SampleConfig: the paper's; 0 = greedy
    top_p: float = 0.95                # SampleConfig: nucleus sampling; 1 = off
    guidance: float = 2.0              # SampleConfig: classifier-free guidance scale; 1 = off
    max_attempts: int = 4              # SampleConfig: draws before a sample is recorded as invalid
    max_panels: int = MAX_PANELS       # SampleConfig: END is forced after this many panels
    candidates: int = 1                # SampleConfig: patterns drawn per sample, the best verified kept
    rounds: int = 1                    # SampleConfig: batches of candidates while the best still disagrees
    batch_size: int = 16               # samples decoded together (one model call per position for all)
    shard_size: int = 256              # samples per chunk: a task, a record file, a resume point
    devices: tuple[str, ...] = ("auto",)  # one worker process per entry ("cuda:0", "cpu", ...); one = in-process
    threads: int = 1                   # CPU threads per worker (decode steps are small: one is as fast)
    contact_sheet_count: int = 24      # patterns drawn on OUT/contact_sheet.png

    def __post_init__(self):
        for name in ("samples_per_prompt", "max_attempts", "max_panels", "candidates", "rounds", "batch_size",
                     "shard_size", "threads"):
            if getattr(self, name) < 1:
                raise ValueError(f"GenerateConfig.{name} must be >= 1, got {getattr(self, name)}")
        if self.seed < 0:
            raise ValueError(f"GenerateConfig.seed must be >= 0, got {self.seed}")
        if self.shard_size % self.batch_size:
            # chunks made of whole batches: the batches (and so the samples) do not depend on the chunking
            raise ValueError(f"shard size {self.shard_size} is not a multiple of batch size {self.batch_size}")
        if not self.devices:
            raise ValueError("GenerateConfig.devices is empty (give at least one, e.g. 'cpu')")
        object.__setattr__(self, "devices", tuple(self.devices))

    def sample_config(self):
        """The SewingGPT SampleConfig of these settings."""
        from dresscode.sewinggpt.sample import SampleConfig

        return SampleConfig(temperature=self.temperature, top_p=self.top_p, guidance=self.guidance,
                            max_attempts=self.max_attempts, max_panels=self.max_panels, candidates=self.candidates,
                            rounds=self.rounds)

    def result_fields(self) -> dict:
        """The fields that change what is generated (chunk keys hash these, and only these)."""
        out = {"seed": self.seed, "temperature": self.temperature, "top_p": self.top_p, "guidance": self.guidance,
               "max_attempts": self.max_attempts, "max_panels": self.max_panels, "batch_size": self.batch_size}
        if self.candidates != 1:  # only then: the chunks of runs made before verified sampling keep their keys
            out["candidates"] = self.candidates
        if self.rounds != 1:
            out["rounds"] = self.rounds
        return out
