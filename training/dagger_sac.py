"""``modpilot train --algo dagger --sac-weight W``: DAgger whose fit is also SAC's actor step.

DAgger alone (``training.dagger``) copies the teacher: its student can be no better than the
law, and every student of the law measured so far fails 3-4 % of fresh flights (near misses,
overtakes) where the suite's goal needs about 1 %. This run keeps DAgger's loop -- flights of
the family, the teacher labelling every state, the aggregated data, the best iterate kept --
and adds what reinforcement learning needs to improve on the teacher (SAC, Haarnoja et al.
2018), in the forms the issue names against the collapse of cloning-then-SAC:

* **the task's reward is learned by critics**: every transition flown (features, the action
  flown, the reward of ``training.rewards``, the next features, whether the flight ended)
  joins a replay buffer beside the labels; two Q networks with LayerNorm (as RLPD, Ball et al.
  2023, and SBX's ``layer_norm``) learn it, with Polyak-averaged targets;
* **critics warmed up before the actor moves**: after iteration 0 (the teacher's flights and
  the first cloning fit) the critics take ``critic_warmup_steps`` updates alone;
* **the teacher's flights stay in every batch** (RLPD's half-and-half): half of each critic
  minibatch is drawn from the teacher's flights, half from the student's;
* **behaviour cloning as a term, not a stage** (TD3+BC, Fujimoto and Gu 2021): the actor's loss
  is DAgger's weighted squared error to the teacher's labels plus ``W x`` SAC's actor objective
  ``(alpha log pi - min Q) / mean |Q|`` -- normalised by the critics' scale, so that W weighs
  the reward against the labels whatever the reward's units. W = 0 is DAgger exactly.

The deterministic student (the network's mean action) is what is evaluated and shipped: a
learned module like DAgger's (``kind = "learned"``, ``algo = "dagger-sac"`` in its card). On its
own training flights the student explores: the raw action (before ``companion.learned.squash``)
gets Gaussian noise of a learned, state-independent spread, tuned with SAC's entropy target.

Resuming is exact as for DAgger: the checkpoint adds ``sac.pt`` (critics, their targets, the
spread, the entropy coefficient and every optimiser) and ``transitions.npz``.
"""
from __future__ import annotations

import math

import numpy as np
import torch

from modpilot.companion.action import ACTION_MIRROR
from modpilot.companion.learned import LearnedPilot, Network, squash

from .dagger import ACTION_WEIGHT, Dagger

INITIAL_LOG_STD = math.log(0.1)  # the exploring student's spread in raw (pre-tanh) units: ~0.1 of a stick's range
INITIAL_ALPHA = 0.01
CRITIC_LEARNING_RATE = 3e-4
TARGET_ENTROPY = -4.0  # -dim(action), SAC's heuristic


def build_critic(inputs: int, hidden: list[int]) -> torch.nn.Module:
    """Q(features, action): LayerNorm after each hidden layer (RLPD), one output."""
    layers, width = [], inputs + len(ACTION_MIRROR)
    for h in hidden:
        layers += [torch.nn.Linear(width, h), torch.nn.LayerNorm(h), torch.nn.ReLU()]
        width = h
    layers.append(torch.nn.Linear(width, 1))
    return torch.nn.Sequential(*layers)


class _Exploring(Network):
    """The student on its training flights: the mean action's raw output plus Gaussian noise."""

    def __init__(self, network: Network, log_std: torch.Tensor):
        super().__init__(network.net, network.features, network.hidden, network.mean, network.std)
        self.log_std = log_std.detach().clone()

    def act(self, features: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            x = (torch.as_tensor(features, dtype=torch.float32) - self.mean) / self.std
            raw = self.net(x.unsqueeze(0))[0]
            return squash(raw + torch.randn(raw.shape) * self.log_std.exp()).numpy()


def _log_prob(raw_mean: torch.Tensor, log_std: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
    """log pi of a tanh-squashed Gaussian sample (the box's affine scaling is a constant, left out as SB3 does)."""
    raw = raw_mean + noise * log_std.exp()
    gaussian = (-0.5 * noise ** 2 - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)
    return gaussian - (2 * (math.log(2) - raw - torch.nn.functional.softplus(-2 * raw))).sum(-1)


class DaggerSAC(Dagger):
    """A DAgger run with SAC's critics and actor term (``cfg.sac_weight > 0``)."""

    def __init__(self, cfg, command: str = ""):
        super().__init__(cfg, command)
        hidden = list(cfg.net_arch)
        self.critics = torch.nn.ModuleList([build_critic(self.size, hidden) for _ in range(2)])
        self.targets = torch.nn.ModuleList([build_critic(self.size, hidden) for _ in range(2)])
        self.targets.load_state_dict(self.critics.state_dict())
        self.log_std = torch.nn.Parameter(torch.full((len(ACTION_MIRROR),), INITIAL_LOG_STD))
        self.log_alpha = torch.nn.Parameter(torch.tensor(math.log(INITIAL_ALPHA)))
        self.critic_optimiser = torch.optim.Adam(self.critics.parameters(), lr=CRITIC_LEARNING_RATE)
        self.std_optimiser = torch.optim.Adam([self.log_std], lr=CRITIC_LEARNING_RATE)
        self.alpha_optimiser = torch.optim.Adam([self.log_alpha], lr=CRITIC_LEARNING_RATE)
        # the transitions beside DAgger's (x, y): the action flown, reward, next features, ended, by the teacher
        self.a = np.zeros((0, 4), np.float32)
        self.r = np.zeros((0,), np.float32)
        self.x2 = np.zeros((0, self.size), np.float32)
        self.done = np.zeros((0,), np.float32)
        self.by_teacher = np.zeros((0,), bool)
        self._pending: list[tuple] = []  # this iteration's transitions, joined in step with DAgger's data
        self.critic_loss = math.nan

    # ------------------------------------------------------------------ the run folder
    def _checkpoint(self) -> None:
        self.ckpt.mkdir(parents=True, exist_ok=True)
        tmp = self.ckpt / "transitions.tmp.npz"
        np.savez(tmp, a=self.a, r=self.r, x2=self.x2, done=self.done, by_teacher=self.by_teacher)
        tmp.replace(self.ckpt / "transitions.npz")
        torch.save({"critics": self.critics.state_dict(), "targets": self.targets.state_dict(),
                    "log_std": self.log_std.detach(), "log_alpha": self.log_alpha.detach(),
                    "critic_optimiser": self.critic_optimiser.state_dict(),
                    "std_optimiser": self.std_optimiser.state_dict(),
                    "alpha_optimiser": self.alpha_optimiser.state_dict()}, self.ckpt / "sac.tmp")
        (self.ckpt / "sac.tmp").replace(self.ckpt / "sac.pt")
        super()._checkpoint()  # state.json last: the checkpoint is whole

    def _load(self) -> None:
        super()._load()
        self._pending = []  # an interrupted iteration's flights go with it
        data = np.load(self.ckpt / "transitions.npz")
        self.a, self.r, self.x2, self.done, self.by_teacher = (data[k] for k in ("a", "r", "x2", "done", "by_teacher"))
        saved = torch.load(self.ckpt / "sac.pt", weights_only=True)
        self.critics.load_state_dict(saved["critics"])
        self.targets.load_state_dict(saved["targets"])
        with torch.no_grad():
            self.log_std.copy_(saved["log_std"])
            self.log_alpha.copy_(saved["log_alpha"])
        for name in ("critic_optimiser", "std_optimiser", "alpha_optimiser"):
            getattr(self, name).load_state_dict(saved[name])

    def _contract(self, cpu_s: float | None = None):
        contract = super()._contract(cpu_s)
        contract.algo = "dagger-sac"
        contract.hyperparameters.update({"sac_weight": self.cfg.sac_weight, "gamma": self.cfg.gamma,
                                         "critic_warmup_steps": self.cfg.critic_warmup_steps,
                                         "critic": "2 x " + " x ".join(map(str, self.cfg.net_arch)) + " LayerNorm",
                                         "explore_std": [round(v, 4) for v in self.log_std.exp().tolist()],
                                         "alpha": round(float(self.log_alpha.detach().exp()), 5)})
        return contract

    # ------------------------------------------------------------------ flying
    def _student(self) -> LearnedPilot:
        student = super()._student()
        if self._exploring:
            student.network = _Exploring(student.network, self.log_std)
        return student

    _exploring = False  # True on the training flights of an iteration; evaluations fly the mean action

    def _iteration(self, log) -> None:
        self._exploring = True
        try:
            super()._iteration(log)
        finally:
            self._exploring = False
        spread = ", ".join(f"{v:.3f}" for v in self.log_std.detach().exp().tolist())
        log(f"  sac: critic loss {self.critic_loss:.4g}, exploration spread {spread}, "
            f"alpha {float(self.log_alpha.detach().exp()):.4g}")

    def evaluate(self) -> dict:
        exploring, self._exploring = self._exploring, False
        try:
            return super().evaluate()
        finally:
            self._exploring = exploring

    def _flight_flown(self, x, actions, rewards, last_x, terminated, by_teacher) -> None:
        """Keep a flight's transitions for the critics: the next features are the flight's shifted by one and, after
        its last step, ``last_x`` (bootstrapped after a timeout: only a terminal end is done)."""
        done = np.zeros(len(x), np.float32)
        done[-1] = float(terminated)
        self._pending.append((actions, rewards, np.concatenate([x[1:], last_x[None]]), done, by_teacher))

    # ------------------------------------------------------------------ learning
    def _join_pending(self) -> None:
        """This iteration's transitions (and their mirror images with --dagger-mirror) after the rest."""
        parts = list(self._pending)
        if self.cfg.dagger_mirror:
            parts += [(a * ACTION_MIRROR, r, x2 * self.mirror, d, t) for a, r, x2, d, t in self._pending]
        self._pending = []
        self.a = np.concatenate([self.a, *(p[0] for p in parts)])
        self.r = np.concatenate([self.r, *(p[1] for p in parts)])
        self.x2 = np.concatenate([self.x2, *(p[2] for p in parts)])
        self.done = np.concatenate([self.done, *(p[3] for p in parts)])
        self.by_teacher = np.concatenate([self.by_teacher, *(np.full(len(p[1]), p[4]) for p in parts)])

    def _batch(self, teacher_rows: torch.Tensor, student_rows: torch.Tensor) -> torch.Tensor:
        """``batch_size`` row indices (SAC's minibatch, 256 by default: a SAC step costs ~4 of DAgger's fit):
        half the teacher's flights, half the student's (all the teacher's while it has flown alone)."""
        size = self.cfg.batch_size
        if len(student_rows) == 0:
            return teacher_rows[torch.randint(len(teacher_rows), (size,))]
        half = size // 2
        return torch.cat([teacher_rows[torch.randint(len(teacher_rows), (half,))],
                          student_rows[torch.randint(len(student_rows), (size - half,))]])

    def _fit(self) -> float:
        self._join_pending()
        if self.state["iteration"] == 0:  # the first cloning fit, then the critics alone
            loss = super()._fit()
            self._train(self.cfg.critic_warmup_steps, actor=False)
            return loss
        return self._train(self.fit_steps(len(self.x)), actor=True)

    def _train(self, steps: int, actor: bool) -> float:
        """``steps`` SAC updates over the aggregated transitions; with ``actor`` the actor's loss is DAgger's
        label error + sac_weight x SAC's normalised actor objective. Returns the mean label error."""
        mean, std = torch.as_tensor(self.mean), torch.as_tensor(self.std)
        x = (torch.as_tensor(self.x) - mean) / std
        x2 = (torch.as_tensor(self.x2) - mean) / std
        y, a = torch.as_tensor(self.y), torch.as_tensor(self.a)
        r, done = torch.as_tensor(self.r), torch.as_tensor(self.done)
        teacher = torch.as_tensor(self.by_teacher)
        teacher_rows, student_rows = torch.nonzero(teacher)[:, 0], torch.nonzero(~teacher)[:, 0]
        gamma, weight = self.cfg.gamma, self.cfg.sac_weight
        self.net.train()
        label_losses, critic_losses = [], []
        for step in range(steps):
            if step % 100 == 0:
                self._check_stop()
            idx = self._batch(teacher_rows, student_rows)
            alpha = self.log_alpha.exp().detach()
            with torch.no_grad():  # the soft Bellman target (SAC's Eq. 3 with twin critics)
                raw2 = self.net(x2[idx])
                noise2 = torch.randn(raw2.shape)
                a2 = squash(raw2 + noise2 * self.log_std.exp())
                q2 = torch.min(*(t(torch.cat([x2[idx], a2], -1))[:, 0] for t in self.targets))
                target = r[idx] + gamma * (1.0 - done[idx]) * (q2 - alpha * _log_prob(raw2, self.log_std, noise2))
            critic_loss = sum(((q(torch.cat([x[idx], a[idx]], -1))[:, 0] - target) ** 2).mean() for q in self.critics)
            self.critic_optimiser.zero_grad()
            critic_loss.backward()
            self.critic_optimiser.step()
            critic_losses.append(critic_loss.item())
            with torch.no_grad():
                for q, t in zip(self.critics, self.targets):
                    for p, pt in zip(q.parameters(), t.parameters()):
                        pt.mul_(1.0 - self.cfg.tau).add_(p, alpha=self.cfg.tau)
            if not actor:
                continue
            raw = self.net(x[idx])
            noise = torch.randn(raw.shape)
            log_pi = _log_prob(raw, self.log_std, noise)
            q = torch.min(*(c(torch.cat([x[idx], squash(raw + noise * self.log_std.exp())], -1))[:, 0]
                            for c in self.critics))
            label_loss = ((squash(raw) - y[idx]) ** 2 * ACTION_WEIGHT).mean()
            sac_loss = (alpha * log_pi - q).mean() / q.abs().mean().detach().clamp_min(1e-6)
            loss = label_loss + weight * sac_loss
            self.optimiser.zero_grad()
            self.std_optimiser.zero_grad()
            loss.backward()
            self.optimiser.step()
            self.std_optimiser.step()
            alpha_loss = -(self.log_alpha * (log_pi.detach() + TARGET_ENTROPY)).mean()
            self.alpha_optimiser.zero_grad()
            alpha_loss.backward()
            self.alpha_optimiser.step()
            label_losses.append(label_loss.item())
        for c in self.critics:  # the critics' grads from the actor's step are not theirs to keep
            c.zero_grad(set_to_none=True)
        self.critic_loss = float(np.mean(critic_losses[-200:])) if critic_losses else math.nan
        return float(np.mean(label_losses[-200:])) if label_losses else math.nan
