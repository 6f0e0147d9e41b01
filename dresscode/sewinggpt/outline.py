"""Keep a panel's outline from crossing itself while it is sampled.

Validation rejects a pattern whose panel outline crosses itself (the 2021 generator's redraw test),
and that was most of what a trained model got wrong: the grammar alone cannot see geometry. The
guard can, because every token before an edge's start vertex is known when that vertex is drawn:

- at edge ``e``'s start y (its x already drawn), each of the ``candidates`` most likely y tokens
  gives a vertex ``v_e`` and with it the whole of edge ``e - 1`` (from ``v_{e-1}``, its control point
  already drawn); a candidate whose edge properly crosses an earlier edge of the panel is masked;
- at edge ``e``'s start x (``e >= 3``), PAD closes the panel with edge ``e - 1`` back to ``v_0``;
  PAD is masked when that closing edge would cross an earlier one.

Curves are compared as the validator sees them (``samples`` points per edge, quadratic Bezier from
the relative control point), in cm through the shards' statistics. Only the most likely candidates
are tested (the nucleus at temperature 0.7 is narrower than 64 tokens); a row left with no valid
token keeps the grammar's set unchanged, so the guard never blocks sampling. Everything is batched
tensor work without a host sync, on CPU and GPU alike.
"""

from __future__ import annotations

import torch

from dresscode.tokens.format import C, C_E


class OutlineGuard:
    """Self-crossing masks for the grammar, from the edge statistics (cm) of the model's shards."""

    def __init__(self, edge_mean, edge_std, *, device: torch.device | str = "cpu", candidates: int = 64,
                 samples: int = 10):
        self.mean = torch.as_tensor(edge_mean, dtype=torch.float32, device=device)  # (4,) x, y, cx, cy
        self.std = torch.as_tensor(edge_std, dtype=torch.float32, device=device)
        self.candidates, self.samples = int(candidates), int(samples)
        self.t = torch.linspace(0.0, 1.0, self.samples, device=device)[:, None]  # (S, 1)

    @classmethod
    def from_stats(cls, stats, device: torch.device | str = "cpu", **kwargs) -> OutlineGuard:
        return cls(stats.edge_mean, stats.edge_std, device=device, **kwargs)

    def values(self, tokens: torch.Tensor) -> torch.Tensor:
        """Edge tokens (..., 4) -> x, y (cm) and the relative control point cx, cy."""
        return (tokens.float() - C) / C_E * self.std + self.mean

    def curves(self, p0: torch.Tensor, p1: torch.Tensor, rel: torch.Tensor) -> torch.Tensor:
        """Points (..., S, 2) along the quadratic edges from p0 to p1 (..., 2), control ``rel`` (..., 2)."""
        chord = p1 - p0
        perp = torch.stack([-chord[..., 1], chord[..., 0]], dim=-1)
        control = p0 + rel[..., :1] * chord + rel[..., 1:] * perp
        t = self.t
        p0, control, p1 = p0[..., None, :], control[..., None, :], p1[..., None, :]
        return (1 - t) ** 2 * p0 + 2 * (1 - t) * t * control + t ** 2 * p1

    def _outline(self, edges: torch.Tensor, count: int) -> torch.Tensor:
        """Segments (B, count * (S - 1), 2, 2) of edges 0 .. count - 1 (vertex i to i + 1)."""
        v = self.values(edges[:, :count + 1])  # (B, count + 1, 4)
        pts = self.curves(v[:, :count, :2], v[:, 1:count + 1, :2], v[:, :count, 2:])  # (B, count, S, 2)
        return torch.stack([pts[:, :, :-1], pts[:, :, 1:]], dim=-2).flatten(1, 2)

    def _crosses(self, new: torch.Tensor, old: torch.Tensor) -> torch.Tensor:
        """new (B, N, S, 2) curves, old (B, M, 2, 2) segments -> (B, N): does curve n properly cross any?"""
        a, b = new[:, :, None, :-1], new[:, :, None, 1:]  # (B, N, 1, S-1, 2)
        c, d = old[:, None, :, None, 0], old[:, None, :, None, 1]  # (B, 1, M, 1, 2)

        def orient(p, q, r):
            return (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0])

        eps = 1e-10
        hit = (orient(c, d, a) * orient(c, d, b) < -eps) & (orient(a, b, c) * orient(a, b, d) < -eps)
        return hit.flatten(2).any(-1)

    def vertex_mask(self, edges: torch.Tensor, edge: int, logits: torch.Tensor, allowed: torch.Tensor) -> torch.Tensor:
        """At edge ``edge``'s start y: ``allowed`` (B, V) without the likely y tokens whose edge crosses.

        ``edges`` (B, K, 4) holds the panel's edge tokens so far (edge ``edge``'s x already set)."""
        if edge < 2:  # edge 0 meets edge 1 only at v_1
            return allowed
        k = min(self.candidates, allowed.shape[1])
        scores = logits.masked_fill(~allowed, float("-inf"))
        top = scores.topk(k, dim=-1).indices  # (B, k)
        prev = self.values(edges[:, edge - 1])  # (B, 4): v_{e-1} and edge e-1's control point
        x = self.values(edges[:, edge])[:, 0]  # (B,)
        y = (top.float() - C) / C_E * self.std[1] + self.mean[1]  # (B, k)
        end = torch.stack([x[:, None].expand_as(y), y], dim=-1)  # (B, k, 2) the candidate vertices
        new = self.curves(prev[:, None, :2].expand_as(end), end, prev[:, None, 2:].expand_as(end))
        bad = self._crosses(new, self._outline(edges, edge - 1))  # (B, k)
        refined = allowed.scatter(1, top, allowed.gather(1, top) & ~bad)
        return torch.where(refined.any(1, keepdim=True), refined, allowed)

    def close_mask(self, edges: torch.Tensor, edge: int) -> torch.Tensor:
        """(B,) at edge ``edge``'s start x: would PAD (closing edge ``edge - 1`` back to v_0) cross?"""
        prev, first = self.values(edges[:, edge - 1]), self.values(edges[:, 0])
        new = self.curves(prev[:, None, :2], first[:, None, :2], prev[:, None, 2:])  # (B, 1, S, 2)
        return self._crosses(new, self._outline(edges, edge - 1))[:, 0]
