"""Sequence policies for lifetime envs, in plain torch: the policy interface, the CICRL paper's
TstepEncoder, three causal backbones and actor-critic heads (the paper's appendix A.2).

Every model carries its memory in a *state*: a tuple of tensors whose first axis is the batch.
Two forms compute the same function:

* ``step(inputs, state) -> (params, value, state)``: one time step of a batch (acting);
* ``forward_sequence(inputs, state, resets) -> (params, value, state)``: ``T`` steps at once
  (training with truncated BPTT); inputs are shaped ``[T, B, ...]`` and ``resets[t, b]`` puts env
  ``b`` back to its initial state just before step ``t``.

A reset marks where a *lifetime* starts. An inner episode starting (``episode_start``) is not a
reset: memory must survive it, which is what lets a policy adapt in context.

Inputs are a dict of tensors (see :func:`as_tensors`): ``"obs"`` (XLand: the ``H×W×2`` tile and
colour ids; Kinetix: ``H×W×3`` uint8 pixels or a flat symbolic vector), ``"prev_action"`` (XLand:
an index, ``n`` meaning none yet; Kinetix: the previous action vector), ``"prev_reward"``
(``[..., 1]``) and ``"episode_start"``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from typing import Protocol

import numpy as np
import torch
import torch.nn.functional as F
from gymnasium import spaces
from torch import nn
from torch.distributions import Categorical, Distribution, Independent, Normal

State = tuple[torch.Tensor, ...]
BACKBONES = ("gru", "gdn", "transformer")


class SequencePolicy(Protocol):
    """What the PPO loop and the evaluation adapter need from a causal sequence model."""

    def initial_state(self, num_envs: int) -> State:
        """The state of ``num_envs`` fresh lifetimes."""
        ...

    def step(self, inputs: Mapping[str, torch.Tensor], state: State) -> tuple[torch.Tensor, torch.Tensor, State]:
        """One step: distribution parameters ``[B, ...]``, value ``[B]``, next state."""
        ...

    def forward_sequence(
        self, inputs: Mapping[str, torch.Tensor], state: State, resets: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, State]:
        """``T`` steps: parameters ``[T, B, ...]``, values ``[T, B]``, the state after step ``T - 1``."""
        ...

    def distribution(self, params: torch.Tensor) -> Distribution:
        """The action distribution that ``params`` (from ``step`` or ``forward_sequence``) describe."""
        ...


def as_tensors(observations: Mapping[str, np.ndarray]) -> dict[str, torch.Tensor]:
    """A batched ``Dict`` observation of a lifetime env as the tensors the models take (no copy unless read-only)."""
    out = {}
    for key, value in observations.items():
        array = np.asarray(value)
        out[key] = torch.as_tensor(array if array.flags.writeable else array.copy())
    return out


def reset_state(state: State, initial: State, mask: torch.Tensor) -> State:
    """``state`` with the envs where ``mask`` is True put back to ``initial``."""
    out = []
    for s, s0 in zip(state, initial):
        m = mask.reshape(-1, *([1] * (s.dim() - 1)))
        out.append(torch.where(m, s0, s))
    return tuple(out)


def index_state(state: State, index: torch.Tensor) -> State:
    """The states of envs ``index`` (batch-first selection)."""
    return tuple(s[index] for s in state)


def _segments(resets: torch.Tensor) -> torch.Tensor:
    """Lifetime segment of every step of a ``[T, B]`` reset mask: 0 until the first reset, then 1, ..."""
    return torch.cumsum(resets.long(), dim=0)


# -- TstepEncoder ----------------------------------------------------------------------------------
class XLandTstepEncoder(nn.Module):
    """XLand-NS time step ``(o_t, a_{t-1}, r_{t-1}, episode start) -> e_t ∈ R^d_model`` (paper A.2.1).

    Tile and colour ids are embedded and concatenated, a 3-layer CNN with 2×2 kernels and ReLU
    reads the view, the previous action goes through an embedding table (index ``num_actions``
    = no action yet), and the previous reward and the episode-start flag are concatenated before a
    final linear projection. Channels 16, 32, 64 and a 16-d action embedding follow XLand-MiniGrid's
    baseline encoder.
    """

    def __init__(
        self,
        view_shape: tuple[int, ...],
        num_tiles: int,
        num_colors: int,
        num_actions: int,
        d_model: int,
        embed_dim: int = 8,
        channels: tuple[int, int, int] = (16, 32, 64),
        action_dim: int = 16,
    ):
        super().__init__()
        height, width, depth = view_shape
        if depth != 2 or min(height, width) < 4:
            raise ValueError(f"the XLand encoder needs an H×W×2 view with H, W >= 4, got {view_shape}")
        self.tile = nn.Embedding(num_tiles, embed_dim)
        self.color = nn.Embedding(num_colors, embed_dim)
        layers: list[nn.Module] = []
        c_in = 2 * embed_dim
        for c_out in channels:
            layers += [nn.Conv2d(c_in, c_out, kernel_size=2), nn.ReLU()]
            c_in = c_out
        self.cnn = nn.Sequential(*layers)
        self.action = nn.Embedding(num_actions + 1, action_dim)
        flat = channels[-1] * (height - 3) * (width - 3)
        self.project = nn.Linear(flat + action_dim + 2, d_model)

    def forward(self, inputs: Mapping[str, torch.Tensor]) -> torch.Tensor:
        view = inputs["obs"]
        lead = view.shape[:-3]
        e = self.features(
            view.reshape(-1, *view.shape[-3:]),
            inputs["prev_action"].reshape(-1),
            inputs["prev_reward"].reshape(-1, 1),
            inputs["episode_start"].reshape(-1),
        )
        return e.reshape(*lead, -1)

    def features(
        self, view: torch.Tensor, prev_action: torch.Tensor, prev_reward: torch.Tensor, episode_start: torch.Tensor
    ) -> torch.Tensor:
        """``e_t [N, d_model]`` from ids ``view [N, H, W, 2]``, action indices, rewards ``[N, 1]``, start flags."""
        view = view.long()
        grid = torch.cat([self.tile(view[..., 0]), self.color(view[..., 1])], dim=-1)  # [N, H, W, 2E]
        image = self.cnn(grid.permute(0, 3, 1, 2)).flatten(1)
        action = self.action(prev_action.long())
        flags = torch.cat([prev_reward.float(), episode_start.float()[:, None]], dim=1)
        return self.project(torch.cat([image, action, flags], dim=1))


class PixelTstepEncoder(nn.Module):
    """Kinetix-NS time step from RGB pixels (paper A.2.1): a 2-layer CNN (8×8 stride 4, then 4×4
    stride 2, ReLU, as Atari encoders), the previous continuous action through a linear layer, the
    previous reward and the episode-start flag, concatenated and projected to ``d_model``."""

    def __init__(
        self,
        image_shape: tuple[int, ...],
        action_size: int,
        d_model: int,
        channels: tuple[int, int] = (32, 64),
        action_dim: int = 32,
    ):
        super().__init__()
        height, width, depth = image_shape
        if depth != 3 or min(height, width) < 16:
            raise ValueError(f"the pixel encoder needs an H×W×3 image with H, W >= 16, got {image_shape}")
        self.cnn = nn.Sequential(
            nn.Conv2d(3, channels[0], kernel_size=8, stride=4),
            nn.ReLU(),
            nn.Conv2d(channels[0], channels[1], kernel_size=4, stride=2),
            nn.ReLU(),
        )
        with torch.no_grad():
            flat = self.cnn(torch.zeros(1, 3, height, width)).numel()
        self.action = nn.Linear(action_size, action_dim)
        self.project = nn.Linear(flat + action_dim + 2, d_model)

    def forward(self, inputs: Mapping[str, torch.Tensor]) -> torch.Tensor:
        pixels = inputs["obs"]
        lead = pixels.shape[:-3]
        pixels = pixels.reshape(-1, *pixels.shape[-3:]).permute(0, 3, 1, 2).float() / 255.0
        e = self.features(
            pixels,
            inputs["prev_action"].reshape(pixels.shape[0], -1),
            inputs["prev_reward"].reshape(-1, 1),
            inputs["episode_start"].reshape(-1),
        )
        return e.reshape(*lead, -1)

    def features(
        self, image: torch.Tensor, prev_action: torch.Tensor, prev_reward: torch.Tensor, episode_start: torch.Tensor
    ) -> torch.Tensor:
        """``e_t [N, d_model]`` from ``image [N, 3, H, W]`` in [0, 1], actions ``[N, A]``, rewards, start flags."""
        pixels = self.cnn(image.float()).flatten(1)
        action = self.action(prev_action.float())
        flags = torch.cat([prev_reward.float(), episode_start.float()[:, None]], dim=1)
        return self.project(torch.cat([pixels, action, flags], dim=1))


class VectorTstepEncoder(nn.Module):
    """A time step with a flat vector observation (e.g. Kinetix's ``obs_mode="symbolic"``): the
    observation through a ReLU MLP, the previous action through an embedding table (``Discrete``)
    or a linear layer (``Box``), the previous reward and the episode-start flag, projected to ``d_model``."""

    def __init__(self, obs_size: int, prev_action: spaces.Space, d_model: int, hidden: int = 64, action_dim: int = 16):
        super().__init__()
        self.obs = nn.Sequential(nn.Linear(obs_size, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU())
        self.discrete = isinstance(prev_action, spaces.Discrete)
        if isinstance(prev_action, spaces.Discrete):
            self.action: nn.Module = nn.Embedding(int(prev_action.n), action_dim)
        elif isinstance(prev_action, spaces.Box):
            self.action = nn.Linear(int(np.prod(prev_action.shape)), action_dim)
        else:
            raise ValueError(f"prev_action must be a Discrete or Box space, got {prev_action}")
        self.project = nn.Linear(hidden + action_dim + 2, d_model)

    def forward(self, inputs: Mapping[str, torch.Tensor]) -> torch.Tensor:
        start = inputs["episode_start"]
        lead = start.shape
        n = start.numel()
        obs = self.obs(inputs["obs"].float().reshape(n, -1))
        prev = inputs["prev_action"]
        action = self.action(prev.long().reshape(n) if self.discrete else prev.float().reshape(n, -1))
        flags = torch.cat([inputs["prev_reward"].float().reshape(n, 1), start.float().reshape(n, 1)], dim=1)
        return self.project(torch.cat([obs, action, flags], dim=1)).reshape(*lead, -1)


def make_encoder(observation_space: spaces.Space, d_model: int) -> nn.Module:
    """The TstepEncoder that fits a lifetime env's ``Dict`` observation space."""
    if not isinstance(observation_space, spaces.Dict) or not {"obs", "prev_action"} <= set(observation_space.spaces):
        raise ValueError(f"a lifetime env's Dict observation space is needed, got {observation_space}")
    view = observation_space["obs"]
    prev = observation_space["prev_action"]
    if isinstance(view, spaces.Box) and len(view.shape) == 1:
        return VectorTstepEncoder(int(view.shape[0]), prev, d_model)
    if not isinstance(view, spaces.Box) or len(view.shape) != 3:
        raise ValueError(f"observation 'obs' must be a flat or an H×W×C Box, got {view}")
    if view.shape[-1] == 2 and isinstance(prev, spaces.Discrete):
        high = np.asarray(view.high).reshape(-1, 2).max(axis=0)
        return XLandTstepEncoder(view.shape, int(high[0]) + 1, int(high[1]) + 1, int(prev.n) - 1, d_model)
    if view.shape[-1] == 3 and isinstance(prev, spaces.Box):
        return PixelTstepEncoder(view.shape, int(np.prod(prev.shape)), d_model)
    raise ValueError(f"no TstepEncoder for obs {view} with prev_action {prev}; use XLand ids or Kinetix pixels")


# -- backbones -------------------------------------------------------------------------------------
class Backbone(nn.Module):
    """A causal sequence model over ``d_model`` features with a batch-first state (see the module docstring)."""

    def initial_state(self, num_envs: int) -> State:
        raise NotImplementedError

    def step(self, x: torch.Tensor, state: State) -> tuple[torch.Tensor, State]:
        """``x [B, d]`` -> ``y [B, d]`` and the next state."""
        raise NotImplementedError

    def forward_sequence(self, x: torch.Tensor, state: State, resets: torch.Tensor) -> tuple[torch.Tensor, State]:
        """``x [T, B, d]`` -> ``y [T, B, d]`` and the state after the last step."""
        raise NotImplementedError


class RMSNorm(nn.Module):
    def __init__(self, dim: int, eps: float = 1e-6):
        super().__init__()
        self.weight = nn.Parameter(torch.ones(dim))
        self.eps = eps

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x * torch.rsqrt(x.pow(2).mean(-1, keepdim=True) + self.eps) * self.weight


class MLP(nn.Module):
    """The feed-forward half of a pre-norm residual block."""

    def __init__(self, d_model: int, ratio: int):
        super().__init__()
        self.norm = RMSNorm(d_model)
        self.up = nn.Linear(d_model, ratio * d_model)
        self.down = nn.Linear(ratio * d_model, d_model)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.down(F.gelu(self.up(self.norm(x))))


class GRUBackbone(Backbone):
    """A stack of GRU layers; state ``(h [B, layers, d],)``, zeros at a lifetime start.

    The sequence form runs ``nn.GRU`` over the stretches between reset times (resets are rare:
    one per lifetime), zeroing the state of the resetting envs at each cut.
    """

    def __init__(self, d_model: int, layers: int = 1):
        super().__init__()
        self.d_model, self.layers = d_model, layers
        self.gru = nn.GRU(d_model, d_model, num_layers=layers)

    def initial_state(self, num_envs: int) -> State:
        return (torch.zeros(num_envs, self.layers, self.d_model),)

    def step(self, x: torch.Tensor, state: State) -> tuple[torch.Tensor, State]:
        y, h = self.gru(x[None], state[0].transpose(0, 1).contiguous())
        return y[0], (h.transpose(0, 1),)

    def forward_sequence(self, x: torch.Tensor, state: State, resets: torch.Tensor) -> tuple[torch.Tensor, State]:
        h = state[0].transpose(0, 1).contiguous()
        length = x.shape[0]
        cuts = [0, *(int(t) for t in torch.nonzero(resets.any(dim=1)).flatten() if t > 0), length]
        outputs = []
        for start, stop in itertools.pairwise(cuts):
            h = h * (~resets[start]).to(h.dtype)[None, :, None]
            y, h = self.gru(x[start:stop], h)
            outputs.append(y)
        return torch.cat(outputs), (h.transpose(0, 1),)


class GatedDeltaNetLayer(Backbone):
    """The gated delta rule ``S_t = S_{t-1} α_t (I − β_t k_t k_tᵀ) + β_t v_t k_tᵀ``, ``o_t = S_t q_t``
    (paper A.2.2, after Gated DeltaNet), per head, with a short causal convolution before it.

    ``q, k, v`` come from a linear map, a depthwise causal convolution (``conv_kernel`` taps) and
    SiLU; ``q`` and ``k`` are L2-normalised; ``β_t = σ(·)`` and ``α_t = exp(−e^{A} softplus(·))``
    are per head and data-dependent. Head outputs are RMS-normalised and gated by SiLU of the input.
    State: ``S [B, H, d_head, d_head]`` and the convolution's last ``conv_kernel − 1`` inputs.

    ``step`` applies the update one step at a time; ``forward_sequence`` computes the same recurrence
    chunkwise: within a chunk, writing ``S_t = α_t S_{t-1} + δ_t k_tᵀ`` with
    ``δ_t = β_t (v_t − α_t S_{t-1} k_t)``, the ``δ`` of all steps solve one unit lower-triangular
    system, and outputs and the final state follow by matrix products (decays taken in log space;
    a reset cuts every term that crosses it).
    """

    def __init__(self, d_model: int, heads: int, conv_kernel: int = 4):
        super().__init__()
        if d_model % heads:
            raise ValueError(f"d_model ({d_model}) must be divisible by heads ({heads})")
        if conv_kernel < 2:
            raise ValueError(f"conv_kernel must be >= 2, got {conv_kernel}")
        self.heads, self.d_head, self.kernel = heads, d_model // heads, conv_kernel
        inner = heads * self.d_head
        self.qkv = nn.Linear(d_model, 3 * inner, bias=False)
        self.conv = nn.Parameter(torch.zeros(3 * inner, conv_kernel))
        with torch.no_grad():
            self.conv[:, -1] = 1.0  # starts as the identity on the current input
            self.conv.add_(0.1 * torch.randn_like(self.conv) / math.sqrt(conv_kernel))
        self.beta = nn.Linear(d_model, heads)
        self.alpha = nn.Linear(d_model, heads)
        # α ≈ 0.992–0.998 at the start: memory spans hundreds of steps before training shapes it
        self.a_log = nn.Parameter(torch.log(torch.empty(heads).uniform_(1.0, 4.0)))
        self.dt_bias = nn.Parameter(torch.full((heads,), math.log(math.expm1(0.002))))
        self.gate = nn.Linear(d_model, inner)
        self.out_norm = RMSNorm(self.d_head)
        self.out = nn.Linear(inner, d_model)

    def initial_state(self, num_envs: int) -> State:
        inner = self.heads * self.d_head
        return (
            torch.zeros(num_envs, self.heads, self.d_head, self.d_head),
            torch.zeros(num_envs, self.kernel - 1, 3 * inner),
        )

    def _gates(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        beta = torch.sigmoid(self.beta(x))
        log_alpha = -self.a_log.exp() * F.softplus(self.alpha(x) + self.dt_bias)
        return beta, log_alpha

    def _heads(self, u: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        u = F.silu(u).unflatten(-1, (3, self.heads, self.d_head))
        q, k, v = u.unbind(-3)
        q = F.normalize(q, dim=-1) / math.sqrt(self.d_head)
        return q, F.normalize(k, dim=-1), v

    def _output(self, o: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
        o = self.out_norm(o).flatten(-2) * F.silu(self.gate(x))
        return self.out(o)

    def step(self, x: torch.Tensor, state: State) -> tuple[torch.Tensor, State]:
        s, buf = state
        window = torch.cat([buf, self.qkv(x)[:, None]], dim=1)  # [B, K, C]
        q, k, v = self._heads(torch.einsum("bkc,ck->bc", window, self.conv))
        beta, log_alpha = self._gates(x)
        alpha, beta = log_alpha.exp()[..., None, None], beta[..., None, None]
        # S α (I − β k kᵀ) + β v kᵀ, with the product taken as S − β (S k) kᵀ: O(d²) per head, not O(d³)
        sk = s @ k[..., None]
        s = alpha * (s - beta * sk * k[..., None, :]) + beta * v[..., :, None] * k[..., None, :]
        o = (s @ q[..., None])[..., 0]
        return self._output(o, x), (s, window[:, 1:])

    def forward_sequence(
        self, x: torch.Tensor, state: State, resets: torch.Tensor, chunk: int = 32
    ) -> tuple[torch.Tensor, State]:
        s, buf = state
        length = x.shape[0]
        seg = _segments(resets)  # [T, B]
        # short convolution: tap j reads the input j steps back, if it is in the same lifetime
        u = torch.cat([buf.transpose(0, 1), self.qkv(x)], dim=0)  # [K-1+T, B, C]
        useg = torch.cat([torch.zeros(self.kernel - 1, seg.shape[1], dtype=seg.dtype), seg], dim=0)
        conv = torch.zeros_like(u[self.kernel - 1 :])
        for j in range(self.kernel):
            lo = self.kernel - 1 - j
            same = (useg[lo : lo + length] == seg)[..., None].to(u.dtype)
            conv = conv + u[lo : lo + length] * same * self.conv[:, self.kernel - 1 - j]
        tail = u[-(self.kernel - 1) :] * (useg[-(self.kernel - 1) :] == seg[-1])[..., None].to(u.dtype)
        q, k, v = (t.permute(1, 2, 0, 3) for t in self._heads(conv))  # [B, H, T, d]
        beta, log_alpha = (t.permute(1, 2, 0) for t in self._gates(x))  # [B, H, T]
        seg_b = seg.transpose(0, 1)[:, None, :]  # [B, 1, T]
        outputs = []
        for c0 in range(0, length, chunk):
            c1 = min(c0 + chunk, length)
            o, s = self._chunk(q[..., c0:c1, :], k[..., c0:c1, :], v[..., c0:c1, :],
                               beta[..., c0:c1], log_alpha[..., c0:c1], seg_b[..., c0:c1], s)  # fmt: skip
            outputs.append(o)
            seg_b = seg_b - seg_b[..., c1 - 1 : c1]  # the next chunk counts resets since this state
        o = torch.cat(outputs, dim=2).permute(2, 0, 1, 3)  # [T, B, H, d]
        return self._output(o, x), (s, tail.transpose(0, 1))

    @staticmethod
    def _chunk(q, k, v, beta, log_alpha, seg, s0):
        """One chunk of the recurrence from state ``s0``; ``seg`` counts resets since ``s0``."""
        size = q.shape[-2]
        g = torch.cumsum(log_alpha, dim=-1)  # a reset's own α never enters: terms crossing it are cut
        carry = (seg == 0).to(q.dtype)  # steps still in s0's lifetime
        decay0 = g.exp() * carry  # [B, H, C]: how much of s0 reaches step t
        idx = torch.arange(size)
        causal = idx[:, None] >= idx[None, :]
        same = (seg[..., :, None] == seg[..., None, :]) & causal  # [B, 1, C, C]
        gamma = torch.where(same, g[..., :, None] - g[..., None, :], -torch.inf).exp()  # [B, H, C, C]
        kk = k @ k.transpose(-1, -2)
        lower = (beta[..., :, None] * gamma * kk).tril(-1)
        rhs = beta[..., None] * (v - decay0[..., None] * (k @ s0.transpose(-1, -2)))
        eye = torch.eye(size, dtype=q.dtype)
        delta = torch.linalg.solve_triangular(eye + lower, rhs, upper=False, unitriangular=True)
        o = decay0[..., None] * (q @ s0.transpose(-1, -2)) + ((q @ k.transpose(-1, -2)) * gamma) @ delta
        last = gamma[..., -1, :]  # [B, H, C]: decay from step i to the chunk's end (0 across a reset)
        s = decay0[..., -1, None, None] * s0 + (delta * last[..., None]).transpose(-1, -2) @ k
        return o, s


class CausalAttentionLayer(Backbone):
    """Multi-head causal self-attention over a window of the last ``context`` steps of the same
    lifetime, with rotary positions (lifetime step index); the state is the KV cache.

    State: keys and values of the last ``context − 1`` steps ``[B, context − 1, H, d_head]`` (keys
    already rotated), which of them are valid (same lifetime) ``[B, context − 1]``, and the
    position of the next step ``[B]``.
    """

    inv_freq: torch.Tensor

    def __init__(self, d_model: int, heads: int, context: int):
        super().__init__()
        if d_model % heads or (d_model // heads) % 2:
            raise ValueError(f"d_model ({d_model}) must split into {heads} heads of even size")
        if context < 2:
            raise ValueError(f"context must be >= 2, got {context}")
        self.heads, self.d_head, self.context = heads, d_model // heads, context
        self.qkv = nn.Linear(d_model, 3 * d_model)
        self.out = nn.Linear(d_model, d_model)
        self.norm = RMSNorm(d_model)
        inv = 1.0 / (10000.0 ** (torch.arange(0, self.d_head, 2).float() / self.d_head))
        self.register_buffer("inv_freq", inv, persistent=False)

    def initial_state(self, num_envs: int) -> State:
        w = self.context - 1
        zeros = torch.zeros(num_envs, w, self.heads, self.d_head)
        return zeros, zeros.clone(), torch.zeros(num_envs, w, dtype=torch.bool), torch.zeros(num_envs, dtype=torch.long)

    def _rotate(self, x: torch.Tensor, pos: torch.Tensor) -> torch.Tensor:
        """Rotary embedding of ``x [..., H, d]`` at integer positions ``pos [...]``."""
        angle = pos[..., None].to(x.dtype) * self.inv_freq  # [..., d/2]
        cos, sin = angle.cos()[..., None, :], angle.sin()[..., None, :]
        x1, x2 = x[..., 0::2], x[..., 1::2]
        return torch.stack([x1 * cos - x2 * sin, x1 * sin + x2 * cos], dim=-1).flatten(-2)

    def _qkv(self, x: torch.Tensor, pos: torch.Tensor):
        q, k, v = self.qkv(self.norm(x)).unflatten(-1, (3, self.heads, self.d_head)).unbind(-3)
        return self._rotate(q, pos), self._rotate(k, pos), v

    def step(self, x: torch.Tensor, state: State) -> tuple[torch.Tensor, State]:
        k_cache, v_cache, valid, pos = state
        q, k, v = self._qkv(x, pos)  # [B, H, d]
        keys = torch.cat([k_cache, k[:, None]], dim=1)  # [B, W, H, d]
        values = torch.cat([v_cache, v[:, None]], dim=1)
        mask = torch.cat([valid, torch.ones_like(valid[:, :1])], dim=1)  # [B, W]
        scores = torch.einsum("bhd,bwhd->bhw", q, keys) / math.sqrt(self.d_head)
        weights = torch.softmax(scores.masked_fill(~mask[:, None, :], -torch.inf), dim=-1)
        o = torch.einsum("bhw,bwhd->bhd", weights, values)
        new_state = (keys[:, 1:], values[:, 1:], mask[:, 1:], pos + 1)
        return x + self.out(o.flatten(-2)), new_state

    def forward_sequence(self, x: torch.Tensor, state: State, resets: torch.Tensor) -> tuple[torch.Tensor, State]:
        k_cache, v_cache, valid, pos0 = state
        length, batch = x.shape[:2]
        w = self.context - 1
        idx = torch.arange(length)[:, None].expand(length, batch)
        last_reset = torch.cummax(torch.where(resets, idx, -1), dim=0).values
        pos = torch.where(last_reset >= 0, idx - last_reset, pos0[None] + idx)  # [T, B]
        seg = _segments(resets).transpose(0, 1)  # [B, T]
        q, k, v = (t.transpose(0, 1) for t in self._qkv(x, pos))  # [B, T, H, d]
        keys = torch.cat([k_cache, k], dim=1)  # [B, W+T, H, d]
        values = torch.cat([v_cache, v], dim=1)
        key_valid = torch.cat([valid, torch.ones(batch, length, dtype=torch.bool)], dim=1)
        key_seg = torch.cat([torch.zeros(batch, w, dtype=seg.dtype), seg], dim=1)
        qi = torch.arange(length)[:, None] + w  # a query's index among the keys
        kj = torch.arange(w + length)[None, :]
        window = (kj <= qi) & (kj > qi - self.context)  # [T, W+T]
        mask = window[None] & key_valid[:, None, :] & (key_seg[:, None, :] == seg[:, :, None])  # [B, T, W+T]
        o = F.scaled_dot_product_attention(
            q.transpose(1, 2), keys.transpose(1, 2), values.transpose(1, 2), attn_mask=mask[:, None]
        )  # [B, H, T, d]
        y = x + self.out(o.permute(2, 0, 1, 3).flatten(-2))
        tail_valid = key_valid[:, -w:] & (key_seg[:, -w:] == seg[:, -1:])
        return y, (keys[:, -w:], values[:, -w:], tail_valid, pos[-1] + 1)


class _Stack(Backbone):
    """Pre-norm residual layers (a mixing layer, then an MLP) and a final norm; the state is the
    concatenation of the layers' states."""

    def __init__(self, mixers: list[Backbone], d_model: int, mlp_ratio: int, residual: bool):
        super().__init__()
        self.layers: list[Backbone] = list(mixers)  # plain list for typing; registered below
        self.mixers = nn.ModuleList(mixers)
        self.norms = nn.ModuleList(RMSNorm(d_model) if residual else nn.Identity() for _ in mixers)
        self.mlps = nn.ModuleList(MLP(d_model, mlp_ratio) for _ in mixers)
        self.residual = residual  # False: the mixer adds its own residual (attention does)
        self.final_norm = RMSNorm(d_model)
        self._sizes = [len(m.initial_state(1)) for m in mixers]

    def initial_state(self, num_envs: int) -> State:
        return tuple(s for m in self.layers for s in m.initial_state(num_envs))

    def _split(self, state: State) -> list[State]:
        out, i = [], 0
        for n in self._sizes:
            out.append(tuple(state[i : i + n]))
            i += n
        return out

    def _run(self, x, states, call):
        new: list[torch.Tensor] = []
        for mixer, norm, mlp, s in zip(self.layers, self.norms, self.mlps, self._split(states)):
            y, s = call(mixer, norm(x), s)
            x = mlp(x + y if self.residual else y)
            new.extend(s)
        return self.final_norm(x), tuple(new)

    def step(self, x: torch.Tensor, state: State) -> tuple[torch.Tensor, State]:
        return self._run(x, state, lambda m, h, s: m.step(h, s))

    def forward_sequence(self, x: torch.Tensor, state: State, resets: torch.Tensor) -> tuple[torch.Tensor, State]:
        return self._run(x, state, lambda m, h, s: m.forward_sequence(h, s, resets))


def make_backbone(
    name: str, d_model: int, layers: int = 1, heads: int = 4, context: int = 128, mlp_ratio: int = 2
) -> Backbone:
    """``"gru"``, ``"gdn"`` (gated delta rule) or ``"transformer"`` (causal, ``context`` steps)."""
    if name == "gru":
        return GRUBackbone(d_model, layers)
    if name == "gdn":
        deltas: list[Backbone] = [GatedDeltaNetLayer(d_model, heads) for _ in range(layers)]
        return _Stack(deltas, d_model, mlp_ratio, True)
    if name == "transformer":
        mixers: list[Backbone] = [CausalAttentionLayer(d_model, heads, context) for _ in range(layers)]
        return _Stack(mixers, d_model, mlp_ratio, False)
    raise ValueError(f"backbone must be one of {', '.join(BACKBONES)}, got {name!r}")


# -- the policy --------------------------------------------------------------------------------------
def _init(layer: nn.Linear, gain: float) -> nn.Linear:
    nn.init.orthogonal_(layer.weight, gain)
    nn.init.zeros_(layer.bias)
    return layer


class ActorCritic(nn.Module):
    """TstepEncoder → backbone → actor and critic heads; implements :class:`SequencePolicy`.

    The critic is a linear layer (paper A.2.1). The actor is a Tanh MLP giving logits for a
    ``Discrete`` action space, or, for a ``Box``, two Tanh MLPs giving the mean and log standard
    deviation of a diagonal Gaussian (its samples must be clipped to the box before stepping).
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        backbone: str = "gru",
        d_model: int = 128,
        layers: int = 1,
        heads: int = 4,
        context: int = 128,
        head_hidden: int = 64,
    ):
        super().__init__()
        self.encoder = make_encoder(observation_space, d_model)
        self.backbone = make_backbone(backbone, d_model, layers, heads, context)
        self.critic = _init(nn.Linear(d_model, 1), 1.0)
        if isinstance(action_space, spaces.Discrete):
            self.discrete = True
            self.action_shape: tuple[int, ...] = ()
            self.actor = nn.Sequential(
                _init(nn.Linear(d_model, head_hidden), math.sqrt(2)),
                nn.Tanh(),
                _init(nn.Linear(head_hidden, int(action_space.n)), 0.01),
            )
        elif isinstance(action_space, spaces.Box):
            self.discrete = False
            self.action_shape = tuple(action_space.shape)
            size = int(np.prod(action_space.shape))

            def mlp(gain: float) -> nn.Sequential:
                hidden = _init(nn.Linear(d_model, head_hidden), math.sqrt(2))
                return nn.Sequential(hidden, nn.Tanh(), _init(nn.Linear(head_hidden, size), gain))

            self.mean, self.log_std = mlp(0.01), mlp(0.01)
        else:
            raise ValueError(f"action space must be Discrete or Box, got {action_space}")

    def initial_state(self, num_envs: int) -> State:
        return self.backbone.initial_state(num_envs)

    def _heads(self, h: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        value = self.critic(h)[..., 0]
        if self.discrete:
            return self.actor(h), value
        log_std = self.log_std(h).clamp(-5.0, 2.0)
        return torch.cat([self.mean(h), log_std], dim=-1), value

    def step(self, inputs: Mapping[str, torch.Tensor], state: State) -> tuple[torch.Tensor, torch.Tensor, State]:
        h, state = self.backbone.step(self.encoder(inputs), state)
        return (*self._heads(h), state)

    def forward_sequence(
        self, inputs: Mapping[str, torch.Tensor], state: State, resets: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, State]:
        h, state = self.backbone.forward_sequence(self.encoder(inputs), state, resets)
        return (*self._heads(h), state)

    def distribution(self, params: torch.Tensor) -> Distribution:
        if self.discrete:
            return Categorical(logits=params)
        mean, log_std = params.chunk(2, dim=-1)
        shape = (*params.shape[:-1], *self.action_shape)
        return Independent(Normal(mean.reshape(shape), log_std.exp().reshape(shape)), len(self.action_shape))
