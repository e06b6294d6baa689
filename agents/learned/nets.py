"""A per-picker actor for PPO/A2C: one small MLP shared by all pickers, so every picker's tray teaches it.

For the ``call`` and ``residual`` action modes each picker gets the same decision (call / follow BFL / hold)
from its own features, its fill-time features when the observation has them (``envs.features``), a one-hot
picker id (pickers differ in speed) and the shared context (robots, shift). Sharing the weights makes the
policy learn from every picker's trays at once. The critic stays a plain MLP on the whole observation.
Equal-size action dimensions are sampled as one batched Categorical (SB3's MultiCategorical builds one
Categorical per dimension: several times slower).
"""

from __future__ import annotations

from typing import Any

import torch
from stable_baselines3.common.distributions import MultiCategoricalDistribution
from stable_baselines3.common.policies import ActorCriticPolicy
from torch import nn
from torch.distributions import Categorical

from envs.layout import PICKER_FEATURES


class BatchedMultiCategorical(MultiCategoricalDistribution):
    """MultiCategorical with equal dimensions as one Categorical of batch shape (batch, n_dims)."""

    def proba_distribution(self, action_logits: torch.Tensor) -> BatchedMultiCategorical:
        k = self.action_dims[0]
        logits = action_logits.view(-1, len(self.action_dims), k)
        self.distribution = Categorical(logits=logits, validate_args=False)  # type: ignore[assignment]
        return self

    def log_prob(self, actions: torch.Tensor) -> torch.Tensor:
        return self.distribution.log_prob(actions.long()).sum(dim=1)  # type: ignore[union-attr]

    def entropy(self) -> torch.Tensor:
        return self.distribution.entropy().sum(dim=1)  # type: ignore[union-attr]

    def sample(self) -> torch.Tensor:
        return self.distribution.sample()  # type: ignore[union-attr]

    def mode(self) -> torch.Tensor:
        return torch.argmax(self.distribution.logits, dim=-1)  # type: ignore[union-attr]


class PerPickerExtractor(nn.Module):
    """Actor latent (batch, n_pickers * hidden) from a shared per-picker MLP; critic latent from an MLP."""

    def __init__(self, obs_dim: int, n_pickers: int, hidden: int, critic_arch: list[int], extra: int = 0) -> None:
        super().__init__()
        self.n, self.f, self.hidden, self.extra = n_pickers, len(PICKER_FEATURES), hidden, extra
        self.context_dim = obs_dim - self.n * (self.f + extra)
        self.register_buffer("eye", torch.eye(n_pickers))
        self.actor = nn.Sequential(
            nn.Linear(self.f + extra + n_pickers + self.context_dim, hidden),
            nn.Tanh(),
            nn.Linear(hidden, hidden),
            nn.Tanh(),
        )
        layers: list[nn.Module] = []
        width = obs_dim
        for w in critic_arch:
            layers += [nn.Linear(width, w), nn.Tanh()]
            width = w
        self.critic = nn.Sequential(*layers)
        self.latent_dim_pi = n_pickers * hidden
        self.latent_dim_vf = width

    def forward(self, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.forward_actor(features), self.forward_critic(features)

    def forward_actor(self, features: torch.Tensor) -> torch.Tensor:
        b = features.shape[0]
        nf = self.n * self.f
        pickers = features[:, :nf].reshape(b, self.n, self.f)
        context = features[:, nf : nf + self.context_dim].unsqueeze(1).expand(b, self.n, self.context_dim)
        extra = features[:, nf + self.context_dim :].reshape(b, self.n, self.extra)
        ids = self.eye.unsqueeze(0).expand(b, self.n, self.n)
        return self.actor(torch.cat([pickers, extra, ids, context], dim=2)).reshape(b, self.n * self.hidden)

    def forward_critic(self, features: torch.Tensor) -> torch.Tensor:
        return self.critic(features)


class SharedHead(nn.Module):
    """The same Linear(hidden → choices) for every picker's latent block."""

    def __init__(self, n_pickers: int, hidden: int, choices: int) -> None:
        super().__init__()
        self.n, self.hidden, self.choices = n_pickers, hidden, choices
        self.linear = nn.Linear(hidden, choices)
        nn.init.orthogonal_(self.linear.weight, gain=0.01)
        nn.init.zeros_(self.linear.bias)

    @property
    def bias(self) -> torch.Tensor:
        return self.linear.bias

    def forward(self, latent: torch.Tensor) -> torch.Tensor:
        b = latent.shape[0]
        return self.linear(latent.view(b, self.n, self.hidden)).reshape(b, self.n * self.choices)


class PerPickerPolicy(ActorCriticPolicy):
    """ActorCriticPolicy for ``MultiDiscrete([k] * n_pickers)`` with a shared per-picker actor."""

    def __init__(
        self,
        observation_space: Any,
        action_space: Any,
        lr_schedule: Any,
        hidden: int = 64,
        extra_features: int = 0,
        **kwargs: Any,
    ):
        self.extra_features = extra_features  # per-picker features appended after the layout (envs.features)
        self.n_pickers = len(action_space.nvec)
        self.choices = int(action_space.nvec[0])
        self.picker_hidden = hidden
        if any(int(k) != self.choices for k in action_space.nvec):
            raise ValueError("PerPickerPolicy needs equal-size action dimensions")
        super().__init__(observation_space, action_space, lr_schedule, **kwargs)

    def _build_mlp_extractor(self) -> None:
        arch = self.net_arch
        critic = list(arch.get("vf", [])) if isinstance(arch, dict) else list(arch)
        obs_dim = int(self.features_dim)
        self.mlp_extractor = PerPickerExtractor(
            obs_dim, self.n_pickers, self.picker_hidden, critic, self.extra_features
        )

    def _build(self, lr_schedule: Any) -> None:
        super()._build(lr_schedule)
        self.action_net = SharedHead(self.n_pickers, self.picker_hidden, self.choices)
        self.action_dist = BatchedMultiCategorical(list(self.action_space.nvec))
        self.optimizer = self.optimizer_class(self.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data["hidden"] = self.picker_hidden
        data["extra_features"] = self.extra_features
        return data
