"""``--algo ppo --init-from LEARNED``: PPO fine-tuning of a learned student, kickstarted from its network.

A learned module (``companion.learned``: a network over a feature set, trained by DAgger) becomes PPO's
actor as it is, and PPO optimises the mission's return from there (``docs/training.md``, "Past the
teacher"). What keeps the student's skill while the return is climbed -- each a remedy the literature
found for a failure of naive fine-tuning (``shared/LEARNING.md``):

* **the same actor**: the policy's mean is the student's network, its input normalisation and its
  tanh squash into the action box (:class:`StudentPolicy`), so PPO starts exactly where DAgger ended;
  the Gaussian's log-std starts small (``ppo.log_std_init``: -2.5 is a std of 8 % of the half-box),
  not SB3's 0, which turns a deterministic student into a random one (SAC's collapse from 76 to 44 %);
* **a critic warm-up** (PIRLNav, Ramrakhya et al. 2023): for the first ``ppo.critic_warmup_steps``
  env steps only the value network learns, on the student's own rollouts; the actor and its
  log-std are held, so the first policy gradients come from a critic that knows the task. The
  critic has its own learning rate (``ppo.critic_learning_rate``): a fresh critic needs Adam's usual
  step while a good actor wants a small one;
* **an anchor to the initial student** (kickstarting, Schmitt et al. 2018; DAPG): the loss adds
  ``w(t) x mean(((mu(s) - mu_0(s)) / half-box)^2)`` over each minibatch, ``mu_0`` the student as it
  began (frozen, saved in the model), ``w(t) = ppo.anchor_weight x 0.5 ^ (t / ppo.anchor_half_life_steps)``
  after the warm-up: the student is held close at first and let go as the return takes over.

The envs are the mission's, seen through the student's feature set (:class:`FeatureObservation`,
the estimation the module flies with on board); the module written is a learned module again
(``network.pt`` + ``module.json``, ``algo = "ppo"``), so the companion, ``modpilot eval`` and the
suites fly it as they fly the student. A resume continues exactly (``training.ppo``'s checkpoint:
the anchor lives in the policy's weights, its schedule in the env-step count).
"""
from __future__ import annotations

import copy

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.utils import explained_variance
from torch.nn import functional as F

from modpilot.companion.action import ACTION_HIGH, ACTION_LOW
from modpilot.companion.features import make_features
from modpilot.companion.learned import build_network, save_network, squash

HALF_BOX = torch.as_tensor((ACTION_HIGH - ACTION_LOW) / 2.0, dtype=torch.float32)


class FeatureObservation(gym.Wrapper):
    """The mission env as a learned module sees it: each observation through the feature set ``features``
    (``companion.features``: the target's track fit, the heading frame, the module's own last actions).
    Each step records the action flown (the box-clipped one) before the next features are built, as
    ``companion.learned.LearnedPilot`` does on board."""

    def __init__(self, env: gym.Env, features: str):
        super().__init__(env)
        self.features = make_features(features, env.unwrapped.world.control_period_s)
        self.observation_space = spaces.Box(-np.inf, np.inf, (self.features.size,), np.float32)

    def reset(self, *, seed=None, options=None):
        obs, info = self.env.reset(seed=seed, options=options)
        trim = self.env.unwrapped.world.trim
        self.features.reset(0.7 if trim is None else trim.throttle_norm)
        return self.features(obs).astype(np.float32), info

    def step(self, action):
        action = np.clip(np.asarray(action, dtype=np.float64), ACTION_LOW, ACTION_HIGH)
        self.features.record(action)
        obs, reward, terminated, truncated, info = self.env.step(action.astype(np.float32))
        return self.features(obs).astype(np.float32), reward, terminated, truncated, info


class Normalise(BaseFeaturesExtractor):
    """The student's input normalisation (the mean and spread of its training data), fixed."""

    def __init__(self, observation_space: spaces.Box, mean: list[float], std: list[float]):
        super().__init__(observation_space, len(mean))
        self.register_buffer("mean", torch.as_tensor(mean, dtype=torch.float32))
        self.register_buffer("std", torch.as_tensor(std, dtype=torch.float32))

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        return (observations - self.mean) / self.std


class StudentPolicy(ActorCriticPolicy):
    """PPO's actor-critic with the student's network as the actor's mean (normalise -> ReLU MLP -> tanh into
    the box), a ReLU critic of ``vf_arch`` beside it, and the initial student frozen as ``anchor``.

    ``student``: a ``network.pt`` of one network (``companion.learned``: hidden widths, input mean and
    std, state dict); it is kept in the model's constructor arguments, so a saved model rebuilds it."""

    def __init__(self, observation_space, action_space, lr_schedule, student: dict, vf_arch=(256, 256), **kwargs):
        hidden = list(student["hidden"])
        kwargs.update(net_arch={"pi": hidden, "vf": list(vf_arch)}, activation_fn=torch.nn.ReLU, ortho_init=False,
                      features_extractor_class=Normalise,
                      features_extractor_kwargs={"mean": [float(v) for v in student["input_mean"]],
                                                 "std": [float(v) for v in student["input_std"]]})
        self.student, self.vf_arch = student, list(vf_arch)
        super().__init__(observation_space, action_space, lr_schedule, **kwargs)
        state = student["state_dict"]
        layers = [k.split(".")[0] for k in state if k.endswith(".weight")]
        with torch.no_grad():
            for i, layer in enumerate(layers[:-1]):  # the hidden layers: Sequential indices 0, 2, 4, ...
                self.mlp_extractor.policy_net[2 * i].weight.copy_(state[f"{layer}.weight"])
                self.mlp_extractor.policy_net[2 * i].bias.copy_(state[f"{layer}.bias"])
            self.action_net.weight.copy_(state[f"{layers[-1]}.weight"])
            self.action_net.bias.copy_(state[f"{layers[-1]}.bias"])
        # two parameter groups, the actor's and the critic's, so that the critic may learn at its own rate
        # (AnchoredPPO.critic_learning_rate); the initial student, frozen, is made after: in neither
        actor = {id(p) for p in self.actor_parameters()}
        self.optimizer = self.optimizer_class(
            [{"params": self.actor_parameters()}, {"params": [p for p in self.parameters() if id(p) not in actor]}],
            lr=lr_schedule(1), **self.optimizer_kwargs)
        self.anchor = build_network(len(student["input_mean"]), hidden)
        self.anchor.load_state_dict(state)
        self.anchor.requires_grad_(False)

    def _get_constructor_parameters(self) -> dict:
        data = super()._get_constructor_parameters()
        for key in ("net_arch", "activation_fn", "ortho_init", "features_extractor_class",
                    "features_extractor_kwargs"):
            data.pop(key, None)  # set by __init__ from the student
        return {**data, "student": self.student, "vf_arch": self.vf_arch}

    def _get_action_dist_from_latent(self, latent_pi: torch.Tensor):
        mean_actions = squash(self.action_net(latent_pi))  # the student's tanh into the box
        return self.action_dist.proba_distribution(mean_actions, self.log_std)

    def mean_action(self, obs: torch.Tensor) -> torch.Tensor:
        """The actor's deterministic action (the Gaussian's mean, in the box)."""
        latent_pi = self.mlp_extractor.forward_actor(self.extract_features(obs, self.pi_features_extractor))
        return squash(self.action_net(latent_pi))

    def anchor_action(self, obs: torch.Tensor) -> torch.Tensor:
        """The initial student's action at ``obs``."""
        return squash(self.anchor(self.extract_features(obs, self.pi_features_extractor)))

    def actor_parameters(self) -> list[torch.nn.Parameter]:
        return [*self.mlp_extractor.policy_net.parameters(), *self.action_net.parameters(), self.log_std]

    def actor_network(self) -> torch.nn.Sequential:
        """The actor as ``companion.learned.build_network``'s MLP (raw outputs: ``squash`` follows)."""
        hidden = list(self.student["hidden"])
        net = build_network(len(self.student["input_mean"]), hidden)
        with torch.no_grad():
            for i in range(len(hidden)):
                net[2 * i].load_state_dict(self.mlp_extractor.policy_net[2 * i].state_dict())
            net[2 * len(hidden)].load_state_dict(self.action_net.state_dict())
        return net.eval()

    def export(self, path, features: str) -> None:
        """The actor as a learned module's ``network.pt`` (``companion.learned``), what flies on board."""
        extractor = self.pi_features_extractor
        save_network(path, self.actor_network(), features, list(self.student["hidden"]), extractor.mean.numpy(),
                     extractor.std.numpy())


class AnchoredPPO(PPO):
    """SB3's PPO with a critic warm-up and a decaying anchor to the initial student (module docstring).
    ``train`` is SB3's ``PPO.train`` (clipped surrogate, value loss, entropy, gradient clipping) with
    the two changes marked."""

    def __init__(self, *args, critic_warmup_steps: int = 0, anchor_weight: float = 0.0,
                 anchor_half_life_steps: int = 500_000, critic_learning_rate: float = 0.0, **kwargs):
        self.critic_warmup_steps = critic_warmup_steps
        self.anchor_weight = anchor_weight
        self.anchor_half_life_steps = anchor_half_life_steps
        self.critic_learning_rate = critic_learning_rate  # 0: the actor's
        super().__init__(*args, **kwargs)

    def _update_learning_rate(self, optimizers) -> None:
        """The actor's group at the schedule's rate, the critic's at ``critic_learning_rate`` (0: the same)."""
        lr = self.lr_schedule(self._current_progress_remaining)
        actor, critic = self.policy.optimizer.param_groups
        actor["lr"], critic["lr"] = lr, self.critic_learning_rate or lr
        self.logger.record("train/learning_rate", lr)
        self.logger.record("train/critic_learning_rate", critic["lr"])

    def anchor_weight_at(self, env_steps: int) -> float:
        """w(t): 0 during the warm-up, then ``anchor_weight`` halved every ``anchor_half_life_steps``."""
        if env_steps <= self.critic_warmup_steps:
            return 0.0
        return self.anchor_weight * 0.5 ** ((env_steps - self.critic_warmup_steps) / self.anchor_half_life_steps)

    def train(self) -> None:
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)
        clip_range = self.clip_range(self._current_progress_remaining)
        warming_up = self.num_timesteps <= self.critic_warmup_steps  # change 1: the actor held still
        actor = self.policy.actor_parameters()
        for p in actor:
            p.requires_grad_(not warming_up)
        anchor_w = self.anchor_weight_at(self.num_timesteps)
        pg_losses, value_losses, entropy_losses, anchor_losses, clip_fractions, approx_kl_divs = [], [], [], [], [], []
        for _ in range(self.n_epochs):
            for data in self.rollout_buffer.get(self.batch_size):
                values, log_prob, entropy = self.policy.evaluate_actions(data.observations, data.actions)
                values = values.flatten()
                advantages = data.advantages
                if self.normalize_advantage and len(advantages) > 1:
                    advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
                ratio = torch.exp(log_prob - data.old_log_prob)
                policy_loss = -torch.min(advantages * ratio,
                                         advantages * torch.clamp(ratio, 1 - clip_range, 1 + clip_range)).mean()
                value_loss = F.mse_loss(data.returns, values)
                entropy_loss = -torch.mean(entropy) if entropy is not None else torch.mean(log_prob)
                if warming_up:
                    loss = self.vf_coef * value_loss
                else:
                    loss = policy_loss + self.ent_coef * entropy_loss + self.vf_coef * value_loss
                if anchor_w > 0.0:  # change 2: the anchor to the initial student
                    drift = (self.policy.mean_action(data.observations) - self.policy.anchor_action(data.observations))
                    anchor_loss = ((drift / HALF_BOX) ** 2).mean()
                    loss = loss + anchor_w * anchor_loss
                    anchor_losses.append(anchor_loss.item())
                pg_losses.append(policy_loss.item())
                value_losses.append(value_loss.item())
                entropy_losses.append(entropy_loss.item())
                clip_fractions.append(torch.mean((torch.abs(ratio - 1) > clip_range).float()).item())
                with torch.no_grad():
                    log_ratio = log_prob - data.old_log_prob
                    approx_kl_divs.append(torch.mean((torch.exp(log_ratio) - 1) - log_ratio).item())
                self.policy.optimizer.zero_grad()
                loss.backward()
                torch.nn.utils.clip_grad_norm_(self.policy.parameters(), self.max_grad_norm)
                self.policy.optimizer.step()
            self._n_updates += 1
        for p in actor:
            p.requires_grad_(True)
        self.logger.record("train/policy_gradient_loss", np.mean(pg_losses))
        self.logger.record("train/value_loss", np.mean(value_losses))
        self.logger.record("train/entropy_loss", np.mean(entropy_losses))
        self.logger.record("train/approx_kl", np.mean(approx_kl_divs))
        self.logger.record("train/clip_fraction", np.mean(clip_fractions))
        self.logger.record("train/explained_variance",
                           explained_variance(self.rollout_buffer.values.flatten(),
                                              self.rollout_buffer.returns.flatten()))
        self.logger.record("train/std", torch.exp(self.policy.log_std).mean().item())
        self.logger.record("train/critic_warmup", float(warming_up))
        self.logger.record("train/anchor_weight", anchor_w)
        if anchor_losses:
            self.logger.record("train/anchor_loss", np.mean(anchor_losses))
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")


def student_pilot(model: PPO, contract):
    """The model's actor as the learned module it ships as (``companion.learned.LearnedPilot``): flown by
    the evaluations exactly as the companion will fly it."""
    from modpilot.companion.learned import LearnedPilot, Network

    policy = model.policy
    extractor = policy.pi_features_extractor
    network = Network(policy.actor_network(), contract.features, list(policy.student["hidden"]),
                      extractor.mean.clone(), extractor.std.clone())
    return LearnedPilot(network, contract, name="training")


def load_student(folder) -> dict:
    """The ``network.pt`` of learned module ``folder`` (one network; an ensemble is refused)."""
    from pathlib import Path

    from modpilot.companion.contract import ModuleError
    from modpilot.companion.learned import NETWORK_FILE, NETWORK_FORMAT

    path = Path(folder).expanduser() / NETWORK_FILE
    data = torch.load(path, map_location="cpu", weights_only=True)
    if data.get("format") != NETWORK_FORMAT:
        raise ModuleError(f"{path}: not one network (format {data.get('format')!r}): PPO fine-tunes one network, "
                          "not an ensemble")
    return copy.deepcopy(data)


__all__ = ["AnchoredPPO", "FeatureObservation", "StudentPolicy", "load_student", "student_pilot"]
