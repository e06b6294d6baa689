"""The full, JSON-serialisable configuration of one training run (saved beside the model to reproduce it)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

from harvestsim.atomic import dumps_strict
from harvestsim.errors import ConfigError
from harvestsim.world import resolve_scenario

from .algorithms import ALGORITHMS, VECTOR_BACKENDS, algorithm

# Seeds: training episodes start from TRAIN_SEED_BASE + 1000 * seed + env rank; periodic (validation)
# evaluation uses eval_seed, eval_seed + 1, ...; `harvestsim evaluate` tests on seeds 0, 1, ... — all disjoint.
TRAIN_SEED_BASE = 1_000_000
POLICIES = ("auto", "mlp", "per-picker")
NATIVE_SOURCES = ("oracle", "confusion", "replay")  # the observation sources envs.vector batches
FEATURES = ("fill", "none")
IMITATION_ALGOS = ("ppo", "a2c", "maskable-ppo")  # actor-critics without recurrent state


@dataclass(frozen=True)
class TrainConfig:
    """What to train (algorithm, scenario, observations, action mode) and how (budget, hyper-parameters)."""

    algo: str = "maskable-ppo"
    scenario: str | dict[str, Any] = "polytunnel"  # a preset name, or a scenario's dict form (scenario_to_dict)
    obs: str = "confusion"
    obs_kwargs: dict[str, float] = field(default_factory=dict)
    action: str = ""  # action mode (envs.wrappers.ACTION_MODES); "" = the algorithm's default
    timesteps: int = 200_000
    seed: int = 0
    n_envs: int = 1
    vector: str = "native"  # how the n_envs are stepped: VECTOR_BACKENDS (native, sb3, sync)
    episode_s: float = 3600.0
    decision_interval_s: float = 5.0
    distance_weight: float = 0.01
    norm_obs: bool = True
    norm_reward: bool = True
    gamma: float = 0.99
    learning_rate: float = 3e-4
    n_steps: int = 512  # PPO / A2C rollout length per env
    batch_size: int = 256  # PPO / DQN minibatch
    n_epochs: int = 10  # PPO
    ent_coef: float = 0.0
    net_arch: tuple[int, ...] = (128, 128)  # MLP policy; for the per-picker policy, the critic
    features: str = "fill"  # extra observation features: fill (envs.features.FillFeaturesWrapper) or none
    policy: str = "auto"  # mlp, per-picker (agents.learned.nets), auto = per-picker for PPO/A2C call/residual
    picker_hidden: int = 64  # per-picker actor width
    # PPO/A2C/MaskablePPO: initial probability, per action dimension, of anything but action 0 (no call /
    # follow BFL / keep plan) — a near-uniform start would send robots everywhere; 0 = SB3's own init.
    initial_departure_prob: float = 0.05
    checkpoint_every: int = 20_000  # timesteps between checkpoints (the last one is kept)
    eval_every: int = 20_000  # timesteps between validation evaluations
    eval_episodes: int = 3
    eval_seed: int = 500_000
    torch_threads: int = 1
    max_minutes: float = 0.0  # wall-clock budget per session: stop early (and save) when spent; 0 = none
    # DAgger from the privileged oracle before RL (agents.learned.imitation): env steps of imitation rounds
    # (one episode of every env per round), 0 = none; native vector env and action mode "call" only.
    imitation_timesteps: int = 0
    imitation_lr: float = 1e-3
    # the teacher calls this many seconds before the oracle would; 105 s is predictive:roster's margin, tuned on
    # validation seeds (3-session library: the student scored 55.4 s on replay with it, 66.0 s with the oracle's calls)
    imitation_lead_s: float = 105.0

    def __post_init__(self) -> None:
        algo = algorithm(self.algo)
        if self.action and self.action not in algo.action_modes:
            raise ConfigError(
                f"TrainConfig.action = {self.action!r} is not usable with {self.algo} "
                f"(allowed: {', '.join(algo.action_modes)})"
            )
        if self.vector not in VECTOR_BACKENDS:
            raise ConfigError(f"TrainConfig.vector = {self.vector!r} (allowed: {', '.join(VECTOR_BACKENDS)})")
        if self.vector == "native" and self.obs not in NATIVE_SOURCES:
            raise ConfigError(
                f"TrainConfig.obs = {self.obs!r} has no native vector env (it batches {', '.join(NATIVE_SOURCES)}): "
                "train it with vector 'sb3' or 'sync'"
            )
        resolve_scenario(self.scenario)
        from harvestsim.observations import available_sources

        if self.obs not in available_sources():
            raise ConfigError(f"TrainConfig.obs = {self.obs!r} (allowed: {', '.join(available_sources())})")
        ranges = {
            "timesteps": (1, 10**9),
            "imitation_timesteps": (0, 10**9),
            "n_envs": (1, 64 if self.vector == "sb3" else 4096),  # sb3: one process per env
            "n_steps": (2, 100_000),
            "batch_size": (2, 100_000),
            "n_epochs": (1, 100),
            "checkpoint_every": (1, 10**9),
            "eval_every": (1, 10**9),
            "eval_episodes": (1, 1000),
            "torch_threads": (1, 256),
            "seed": (0, 2**31 - 1),
            "eval_seed": (0, 2**31 - 1),
        }
        for name, (low, high) in ranges.items():
            value = getattr(self, name)
            if not isinstance(value, int) or not low <= value <= high:
                raise ConfigError(f"TrainConfig.{name} = {value!r} is outside the allowed range [{low}, {high}]")
        if not 0.0 <= self.max_minutes <= 7 * 24 * 60:
            raise ConfigError(f"TrainConfig.max_minutes = {self.max_minutes!r} is outside the allowed range [0, 10080]")
        if not 0.0 < self.gamma <= 1.0:
            raise ConfigError(f"TrainConfig.gamma = {self.gamma!r} is outside the allowed range (0, 1]")
        if not 0.0 < self.learning_rate <= 1.0:
            raise ConfigError(f"TrainConfig.learning_rate = {self.learning_rate!r} is outside the allowed range (0, 1]")
        if not 0.0 < self.imitation_lr <= 1.0:
            raise ConfigError(f"TrainConfig.imitation_lr = {self.imitation_lr!r} is outside the allowed range (0, 1]")
        if not 0.0 <= self.imitation_lead_s <= 3600.0:
            raise ConfigError(f"TrainConfig.imitation_lead_s = {self.imitation_lead_s!r} is outside [0, 3600]")
        if self.imitation_timesteps and (
            self.vector != "native" or self.action_mode != "call" or self.algo not in IMITATION_ALGOS
        ):
            raise ConfigError(
                "TrainConfig.imitation_timesteps needs vector 'native', action 'call' and algo "
                f"{' / '.join(IMITATION_ALGOS)} (got {self.vector}, {self.action_mode}, {self.algo})"
            )
        if not 0.0 <= self.ent_coef <= 1.0:
            raise ConfigError(f"TrainConfig.ent_coef = {self.ent_coef!r} is outside the allowed range [0, 1]")
        if not 0.0 <= self.initial_departure_prob < 1.0:
            raise ConfigError(
                f"TrainConfig.initial_departure_prob = {self.initial_departure_prob!r} is outside the allowed "
                "range [0, 1)"
            )
        if self.features not in FEATURES:
            raise ConfigError(f"TrainConfig.features = {self.features!r} (allowed: {', '.join(FEATURES)})")
        if self.policy not in POLICIES:
            raise ConfigError(f"TrainConfig.policy = {self.policy!r} (allowed: {', '.join(POLICIES)})")
        if self.policy_kind == "per-picker" and (
            self.algo not in ("ppo", "a2c") or self.action_mode not in ("call", "residual")
        ):
            raise ConfigError(
                "TrainConfig.policy = 'per-picker' needs algo ppo or a2c with action call or residual "
                f"(got {self.algo}, {self.action_mode})"
            )
        if not 1 <= self.picker_hidden <= 4096:
            raise ConfigError(f"TrainConfig.picker_hidden = {self.picker_hidden!r} is outside [1, 4096]")
        if not self.net_arch or any(not isinstance(w, int) or w < 1 for w in self.net_arch):
            raise ConfigError(f"TrainConfig.net_arch = {self.net_arch!r} must be positive layer widths")

    @property
    def policy_kind(self) -> str:
        if self.policy != "auto":
            return self.policy
        return "per-picker" if self.algo in ("ppo", "a2c") and self.action_mode in ("call", "residual") else "mlp"

    @property
    def action_mode(self) -> str:
        return self.action or ALGORITHMS[self.algo].action_modes[0]

    def env_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of the TrayDispatchEnv this run trains and validates on."""
        return {
            "scenario": resolve_scenario(self.scenario),
            "obs_source": self.obs,
            "obs_kwargs": dict(self.obs_kwargs),
            "episode_s": self.episode_s,
            "decision_interval_s": self.decision_interval_s,
            "distance_weight": self.distance_weight,
        }

    def to_json(self) -> str:
        data = asdict(self)
        data["action"] = self.action_mode
        data["policy"] = self.policy_kind
        data["net_arch"] = list(self.net_arch)
        return dumps_strict(data, indent=2, sort_keys=True) + "\n"

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ConfigError(f"training config has unknown fields: {', '.join(unknown)}")
        data = dict(data)
        data.setdefault("vector", "sb3")  # runs saved before the native vector env stepped SB3's vec envs
        data.setdefault("imitation_lead_s", 0.0)  # runs saved before the lead existed imitated the oracle's calls
        if "net_arch" in data:
            data["net_arch"] = tuple(data["net_arch"])
        return cls(**data)

    def differences(self, other: TrainConfig, ignore: tuple[str, ...] = ("timesteps", "max_minutes")) -> list[str]:
        """Fields (other than ``ignore``) whose values differ, for a clear resume error."""
        a = replace(self, action=self.action_mode, policy=self.policy_kind)
        b = replace(other, action=other.action_mode, policy=other.policy_kind)
        return [f.name for f in fields(self) if f.name not in ignore and getattr(a, f.name) != getattr(b, f.name)]
