"""Latent-context baselines: PEARL-AC and HiP-MDP-AC (issue 25; the paper's appendix comparison).

**The decision**, as for BC / CQL (:mod:`ise.baselines.dataset`): one guess per attempt. The state s is
the first frame's feature (the BC / CQL observation's first part, ``ObservationSpec``'s first-frame PCA);
the **context** of attempt j is the set C_j = {c_i} of the object's earlier attempts, c_i = [ā_i | h_i]:
the guess (continuous tasks: mapped linearly from the task's guess range onto [−1, 1]; two-mode tasks:
one-hot) and the PCA feature of that attempt's video (the Retrieval Module's query encoding). At
evaluation every earlier attempt is a failure (a success ends the trial), and the context is exactly the
trial's earlier attempts: never θ, never a later attempt (:meth:`LatentPolicy.act`).

**Privileged reward** (what the paper grants these baselines and ISE does not get): on the continuous
tasks r = −|ā − ā*| (ā* the oracle guess of the object's θ on the same [−1, 1] scale: action-level
feedback, dense in the guess error); on the two-mode tasks r = 1[a = a*] (there the error is the outcome).

**Training contexts**: for each training attempt, ``n_contexts`` random subsets of the object's failed
attempts (sizes uniform in 0 … all, the attempt's own outcome possibly among them), as PEARL draws a
task's context from its buffer independently of the RL batch (Rakelly et al. 2019, §4.2, "sampler S_c"):
that is how the critic learns that a guess seen failing fails (Q(a | a failed) = its reward). Evaluation
contexts hold earlier attempts only.

**One-step actor-critic** (every attempt is terminal, so γ plays no part and Q regresses r): continuous,
TD3+BC's objective (Fujimoto & Gu 2021, Eq. 3: the actor maximises λ·Q(s, π(s)) − (π(s) − a)², λ = α /
mean|Q|, α = 2.5); two-mode, a softmax actor maximising E_π[Q] + α_H·H(π) (discrete SAC, Christodoulou
2019), greedy at evaluation.

**PEARL-AC** (Rakelly et al. 2019): an inference network Φ maps each context item to a Gaussian factor
(μ_i, σ_i²); the posterior is their product with the prior as one more factor, q(z | C) ∝ N(0, I)·∏_i
N(μ_i, σ_i²) (their Eq. 5 and §4.1; an empty context gives the prior), permutation-invariant by
construction. z ~ q (reparameterised) conditions the actor π(s, z) and the critic Q(s, z, a); Φ is
trained by the critic's loss plus β·KL(q(z | C) ‖ N(0, I)) (their Eq. 3's information bottleneck, β =
``kl_weight``, their default 0.1); the actor sees z detached (their §4.2). Simplified: at evaluation z is
the posterior mean (deterministic trials; PEARL samples z for posterior-sampling exploration).

**HiP-MDP-AC** (Doshi-Velez & Konidaris 2016; Killian et al. 2017): a latent w_o per training object,
learned jointly with a model of the attempt's outcome T(s, a, w) → (success logit, video feature): Killian
et al.'s transition model T(s, a, w_b) (their Eq. 2), here a deterministic MLP with a N(0, I) prior on w
instead of their Bayesian network (simplified: no posterior over the weights). At test time w is
inferred from the attempts so far as its MAP, argmin_w Σ_i −log p(outcome_i | s, a_i, w) + ‖w‖²/2, by
``infer_steps`` Adam steps from w = 0 (w = 0 before any attempt), as Killian et al. infer w_b by
optimising the same likelihood. The policy is d3rlpy's (TD3+BC on the continuous tasks, discrete SAC on
the two-mode ones) on the observation [s | w], with w inferred so from each training sample's context:
it is trained on the latents it will see.

**HiP-MDP-ISE and PEARL-ISE** (the paper's -ISE rows): ISE with the Retrieval Module replaced by the
method's latent. After each failure the trial's context gives z (PEARL: the posterior mean of q(z | C);
HiP-MDP: the MAP w), and ŝ = [z | 1]·W conditions every candidate plan in place of the retrieved embedding;
generator, rejection and Action Module are ISE's. W is a ridge regression (:data:`MAP_RIDGE`) fitted on
the training objects: for each, z of its own failed attempts → its canonical state vector (what retrieval
returns for it): :func:`fit_latent_map`, :class:`LatentEmbedding`. Simplified: a linear map (the paper
does not say which map it used).

**Why PEARL's actor-critic is not d3rlpy's**: d3rlpy 2.8.0's algorithms take a fixed observation vector
through one encoder per network, built from an ``EncoderFactory``, and their losses take no extra term;
PEARL needs one context encoder shared by actor and critic, trained by the critic's loss plus a KL term
with the actor's gradient stopped. That does not fit without subclassing d3rlpy's internal impl classes,
so the small one-step actor-critic above is written here (HiP-MDP's policy, on a plain vector, is d3rlpy's).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import torch
from torch import nn

from ise.baselines import LATENT_ALGOS, require_d3rlpy  # noqa: F401  (LATENT_ALGOS re-exported)
from ise.baselines.dataset import ObservationSpec, first_frame_features
from ise.envs.spec import get_spec

ALPHA_TD3BC = 2.5
ENTROPY_WEIGHT = 0.05


# --- data ------------------------------------------------------------------------------------------


def scale_guess(task: str, guess) -> float | int:
    """A guess as the networks take it: continuous → [−1, 1] over the guess range; two-mode → mode index."""
    spec = get_spec(task)
    if spec.continuous:
        return float(2.0 * (float(guess) - spec.guess_low) / (spec.guess_high - spec.guess_low) - 1.0)
    return spec.modes.index(str(guess))


def unscale_guess(task: str, a) -> tuple[float | str, bool]:
    """The networks' action → the guess the scripted controller takes, and whether it was clipped."""
    spec = get_spec(task)
    if spec.continuous:
        x = float(np.asarray(a, np.float64).reshape(-1)[0])
        clipped = not np.isfinite(x) or abs(x) > 1.0
        x = float(np.clip(x, -1.0, 1.0)) if np.isfinite(x) else 0.0
        return float(spec.guess_low + (x + 1.0) / 2.0 * (spec.guess_high - spec.guess_low)), clipped
    i = int(np.asarray(a).reshape(-1)[0])
    return spec.modes[int(np.clip(i, 0, len(spec.modes) - 1))], not 0 <= i < len(spec.modes)


def context_item(task: str, guess, history: np.ndarray) -> np.ndarray:
    """c = [ā | h]: one earlier attempt's guess (scaled, or one-hot) and its video's PCA feature."""
    spec = get_spec(task)
    a = scale_guess(task, guess)
    g = np.array([a], np.float32) if spec.continuous else np.eye(len(spec.modes), dtype=np.float32)[a]
    return np.concatenate([g, np.asarray(history, np.float32).reshape(-1)])


def action_size(task: str) -> int:
    spec = get_spec(task)
    return 1 if spec.continuous else len(spec.modes)


def build_latent_data(rows, emb: dict, spec: ObservationSpec, n_contexts: int, seed: int) -> dict:
    """Training samples of the training objects: per attempt, ``n_contexts`` random contexts (subsets of
    the object's failed attempts, module docstring). Arrays: ``state`` (N, ds), ``context`` (N, M, dc), ``mask``
    (N, M) (1 = a context item), ``action`` (N,) scaled float or mode index, ``reward`` (N,); and per
    object (``objects``) the training attempts of the outcome model: ``obj_state``, ``obj_action``,
    ``obj_success``, ``obj_history``, ``obj_index`` (N_att,) rows into ``objects``."""
    task = spec.task
    tspec = get_spec(task)
    frames = first_frame_features(np.asarray(emb["raw"]), spec.n_frames)
    pca = np.asarray(emb["pca"], np.float32)
    rng = np.random.default_rng([seed, 0x1A7E])
    rows = rows.reset_index(drop=True)
    samples, objects, outcome = [], [], []
    for obj, grp in rows.groupby("object_id", sort=True):
        if grp["split"].iloc[0] != "train":
            continue
        grp = grp.sort_values("attempt")
        correct = grp[grp["correct"]]
        if correct.empty:
            continue
        target = scale_guess(task, correct.iloc[0]["guess"] if not tspec.continuous else correct.iloc[0]["guess_value"])
        s = spec.observation(frames[grp.index[0]], None)[: spec.frame_components.shape[0]]
        k_obj = len(objects)
        objects.append(int(obj))
        items = {}
        for i, row in grp.iterrows():
            g = row["guess_value"] if tspec.continuous else row["guess"]
            items[i] = (context_item(task, g, pca[i]), bool(row["success"]), scale_guess(task, g))
            outcome.append((k_obj, s, items[i][2], float(row["success"]), pca[i]))
        failures = [i for i in items if not items[i][1]]
        for i in items:
            a = items[i][2]
            if tspec.continuous:
                r = -abs(float(a) - float(target))
            else:
                r = float(a == target)
            # the object's evidence, this attempt's own outcome included (PEARL's sampler)
            for _ in range(n_contexts):
                n = int(rng.integers(len(failures) + 1))
                pick = [failures[int(j)] for j in rng.permutation(len(failures))[:n]]
                samples.append((s, [items[j][0] for j in pick], a, r))
    if not samples:
        raise ValueError(f"{task}: no training object with a correct-guess attempt for the latent baselines")
    m = max(1, max(len(c) for _, c, *_ in samples))
    dc = action_size(task) + pca.shape[1]  # [ā | h]
    ctx = np.zeros((len(samples), m, dc), np.float32)
    mask = np.zeros((len(samples), m), np.float32)
    for n, (_, c, _, _) in enumerate(samples):
        if c:
            ctx[n, : len(c)] = np.stack(c)
            mask[n, : len(c)] = 1.0
    act_dtype = np.float32 if tspec.continuous else np.int64
    return {
        "state": np.stack([x[0] for x in samples]).astype(np.float32), "context": ctx, "mask": mask,
        "action": np.array([x[2] for x in samples], act_dtype), "reward": np.array([x[3] for x in samples], np.float32),
        "objects": np.array(objects),
        "obj_index": np.array([o[0] for o in outcome]), "obj_state": np.stack([o[1] for o in outcome]).astype(np.float32),
        "obj_action": np.array([o[2] for o in outcome], act_dtype),
        "obj_success": np.array([o[3] for o in outcome], np.float32),
        "obj_history": np.stack([o[4] for o in outcome]).astype(np.float32),
    }


# --- networks --------------------------------------------------------------------------------------


def mlp(d_in: int, hidden: list[int], d_out: int) -> nn.Sequential:
    layers, d = [], d_in
    for h in hidden:
        layers += [nn.Linear(d, h), nn.ReLU()]
        d = h
    return nn.Sequential(*layers, nn.Linear(d, d_out))


class Standardize(nn.Module):
    """(s − mean) / std with the training states' statistics (buffers: saved with the model)."""

    def __init__(self, states: np.ndarray | int):
        """``states``: the training states (N, d), or d alone (identity; a saved model's buffers are loaded next)."""
        super().__init__()
        if isinstance(states, int):
            mean, std = np.zeros(states, np.float32), np.ones(states, np.float32)
        else:
            x = np.asarray(states, np.float32)
            mean, std = x.mean(axis=0), x.std(axis=0) + 1e-6
        self.register_buffer("mean", torch.as_tensor(mean))
        self.register_buffer("std", torch.as_tensor(std))

    def forward(self, s: torch.Tensor) -> torch.Tensor:
        return (s - self.mean) / self.std


class ContextEncoder(nn.Module):
    """PEARL's inference network: a Gaussian factor per context item, multiplied with the N(0, I) prior."""

    def __init__(self, d_item: int, latent_dim: int, hidden: list[int]):
        super().__init__()
        self.net = mlp(d_item, hidden, 2 * latent_dim)
        self.latent_dim = latent_dim

    def posterior(self, context: torch.Tensor, mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(mean, variance) (B, d) of q(z | C) from context (B, M, d_item) and mask (B, M)."""
        out = self.net(context)
        mu, var = out[..., : self.latent_dim], nn.functional.softplus(out[..., self.latent_dim :]) + 1e-4
        prec = 1.0 + (mask[..., None] / var).sum(dim=1)  # the prior N(0, I): precision 1, mean 0
        mean = (mask[..., None] * mu / var).sum(dim=1) / prec
        return mean, 1.0 / prec


class OneStepActorCritic(nn.Module):
    """Actor π(x) and critic Q(x, a) over x = [s | latent] (module docstring's one-step actor-critic)."""

    def __init__(self, d_x: int, n_actions: int, continuous: bool, hidden: list[int]):
        super().__init__()
        self.continuous = continuous
        self.actor = mlp(d_x, hidden, 1 if continuous else n_actions)
        self.critic = mlp(d_x + 1 if continuous else d_x, hidden, 1 if continuous else n_actions)

    def q(self, x: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        if self.continuous:
            return self.critic(torch.cat([x, a.reshape(-1, 1)], dim=1))[:, 0]
        return self.critic(x).gather(1, a.reshape(-1, 1))[:, 0]

    def act(self, x: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.actor(x))[:, 0] if self.continuous else self.actor(x).argmax(dim=1)

    def losses(self, x_critic: torch.Tensor, x_actor: torch.Tensor, a: torch.Tensor, r: torch.Tensor) -> tuple:
        """(critic loss, actor loss); the actor's Q is the critic's, its gradient reaching the actor only."""
        critic = nn.functional.mse_loss(self.q(x_critic, a), r)
        frozen = [p.requires_grad_(False) for p in self.critic.parameters()]
        if self.continuous:
            pi = torch.tanh(self.actor(x_actor))[:, 0]
            q = self.q(x_actor, pi)
            lam = ALPHA_TD3BC / q.abs().mean().detach().clamp_min(1e-6)
            actor = -(lam * q).mean() + ((pi - a) ** 2).mean()
        else:
            logp = torch.log_softmax(self.actor(x_actor), dim=1)
            q_all = self.critic(x_actor)
            actor = -(logp.exp() * (q_all - ENTROPY_WEIGHT * logp)).sum(dim=1).mean()
        for p in frozen:
            p.requires_grad_(True)
        return critic, actor


class Pearl(nn.Module):
    """PEARL-AC: the context encoder and the one-step actor-critic on [standardised s | z]."""

    def __init__(self, d_state: int, d_item: int, n_actions: int, continuous: bool, latent_dim: int, hidden: list[int],
                 states: np.ndarray | None = None):
        super().__init__()
        self.norm = Standardize(d_state if states is None else states)
        self.encoder = ContextEncoder(d_item, latent_dim, hidden)
        self.ac = OneStepActorCritic(d_state + latent_dim, n_actions, continuous, hidden)

    def x(self, s: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        return torch.cat([self.norm(s), z], dim=1)


class OutcomeModel(nn.Module):
    """HiP-MDP's model of an attempt's outcome T(s, a, w) → (success logit, video feature)."""

    def __init__(self, d_state: int, n_actions: int, continuous: bool, latent_dim: int, d_history: int, hidden: list[int],
                 states: np.ndarray | None = None):
        super().__init__()
        self.continuous, self.n_actions = continuous, n_actions
        self.norm = Standardize(d_state if states is None else states)
        self.net = mlp(d_state + (1 if continuous else n_actions) + latent_dim, hidden, 1 + d_history)

    def forward(self, s: torch.Tensor, a: torch.Tensor, w: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        a = a.reshape(-1, 1).float() if self.continuous else nn.functional.one_hot(a.long(), self.n_actions).float()
        out = self.net(torch.cat([self.norm(s), a, w], dim=1))
        return out[:, 0], out[:, 1:]

    def nll(self, s, a, w, success, history, noise_var: float) -> torch.Tensor:
        """Per attempt −log p(outcome | s, a, w) up to a constant: Bernoulli success, Gaussian feature."""
        logit, h = self(s, a, w)
        return (nn.functional.binary_cross_entropy_with_logits(logit, success, reduction="none")
                + ((h - history) ** 2).sum(dim=1) / (2.0 * noise_var))


# --- training --------------------------------------------------------------------------------------


@dataclasses.dataclass
class LatentConfig:
    """What the latent baselines take from the ``baselines`` params."""

    latent_dim: int
    kl_weight: float
    n_contexts: int
    infer_steps: int
    hidden_units: list[int]
    batch_size: int
    n_steps: int
    lr: float = 3e-4
    seed: int = 0


def _batches(n: int, batch: int, steps: int, rng: np.random.Generator):
    for _ in range(steps):
        yield rng.integers(n, size=min(batch, n))


def train_pearl(task: str, data: dict, cfg: LatentConfig, progress=None) -> tuple[Pearl, dict]:
    """PEARL-AC fitted on ``data`` (:func:`build_latent_data`): (model, final losses)."""
    torch.manual_seed(cfg.seed)
    spec = get_spec(task)
    model = Pearl(data["state"].shape[1], data["context"].shape[2], action_size(task), spec.continuous, cfg.latent_dim,
                  list(cfg.hidden_units), states=data["state"])
    opt_critic = torch.optim.Adam([*model.encoder.parameters(), *model.ac.critic.parameters()], lr=cfg.lr)
    opt_actor = torch.optim.Adam(model.ac.actor.parameters(), lr=cfg.lr)
    t = {k: torch.as_tensor(data[k]) for k in ("state", "context", "mask", "action", "reward")}
    rng = np.random.default_rng(cfg.seed)
    last = {}
    for step, idx in enumerate(_batches(len(t["reward"]), cfg.batch_size, cfg.n_steps, rng)):
        s, c, m, a, r = (t[k][idx] for k in ("state", "context", "mask", "action", "reward"))
        mean, var = model.encoder.posterior(c, m)
        z = mean + var.sqrt() * torch.randn_like(mean)
        kl = 0.5 * (var + mean**2 - 1.0 - var.log()).sum(dim=1).mean()
        critic, actor = model.ac.losses(model.x(s, z), model.x(s, z.detach()), a, r)
        opt_critic.zero_grad()
        opt_actor.zero_grad()
        (critic + cfg.kl_weight * kl).backward()
        actor.backward()  # through the critic (frozen in its graph) to the actor: before either step changes weights
        opt_critic.step()
        opt_actor.step()
        if progress is not None:
            progress(step)
        last = {"critic": critic.item(), "actor": actor.item(), "kl": kl.item()}
    return model, last


def train_outcome_model(task: str, data: dict, cfg: LatentConfig) -> tuple[OutcomeModel, float, np.ndarray]:
    """HiP-MDP's outcome model and per-object latents, fitted jointly: (model, feature noise variance, W)."""
    torch.manual_seed(cfg.seed)
    spec = get_spec(task)
    model = OutcomeModel(data["obj_state"].shape[1], action_size(task), spec.continuous, cfg.latent_dim,
                         data["obj_history"].shape[1], list(cfg.hidden_units), states=data["obj_state"])
    w = nn.Parameter(torch.zeros(len(data["objects"]), cfg.latent_dim))
    opt = torch.optim.Adam([*model.parameters(), w], lr=1e-3)
    t = {k: torch.as_tensor(data[k]) for k in ("obj_index", "obj_state", "obj_action", "obj_success", "obj_history")}
    n = len(t["obj_index"])
    rng = np.random.default_rng([cfg.seed, 1])
    for idx in _batches(n, cfg.batch_size, 2 * cfg.n_steps, rng):
        o = t["obj_index"][idx]
        nll = model.nll(t["obj_state"][idx], t["obj_action"][idx], w[o], t["obj_success"][idx], t["obj_history"][idx], 1.0)
        loss = nll.mean() + 0.5 * (w**2).sum() / n  # the N(0, I) prior on each object's latent, per attempt
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        _, h = model(t["obj_state"], t["obj_action"], w[t["obj_index"]])
        noise_var = float(((h - t["obj_history"]) ** 2).mean().clamp_min(1e-4))
    return model, noise_var, w.detach().numpy()


def infer_latents(model: OutcomeModel, noise_var: float, task: str, state: np.ndarray, context: np.ndarray,
                  mask: np.ndarray, steps: int, lr: float = 0.05) -> np.ndarray:
    """HiP-MDP's test-time inference, batched: per row the MAP w of its context (all items failures),
    ``steps`` Adam steps from w = 0; rows without a context item keep w = 0 (the prior's mode)."""
    spec = get_spec(task)
    k = action_size(task)
    b, m, _ = context.shape
    ctx = torch.as_tensor(context, dtype=torch.float32)
    a = ctx[..., 0] if spec.continuous else ctx[..., :k].argmax(dim=-1)
    hist = ctx[..., k:]
    msk = torch.as_tensor(mask, dtype=torch.float32)
    s = torch.as_tensor(state, dtype=torch.float32)[:, None].expand(b, m, -1)
    w = torch.zeros(b, _latent_dim(model, s.shape[-1], k, spec.continuous), requires_grad=True)
    opt = torch.optim.Adam([w], lr=lr)
    for p in model.parameters():
        p.requires_grad_(False)
    zeros = torch.zeros(b * m)
    for _ in range(steps if msk.any() else 0):
        nll = model.nll(s.reshape(b * m, -1), a.reshape(-1), w[:, None].expand(b, m, -1).reshape(b * m, -1), zeros,
                        hist.reshape(b * m, -1), noise_var).reshape(b, m)
        loss = ((nll * msk).sum(dim=1) + 0.5 * (w**2).sum(dim=1)).sum()
        opt.zero_grad()
        loss.backward()
        opt.step()
    for p in model.parameters():
        p.requires_grad_(True)
    return w.detach().numpy()


def _latent_dim(model: OutcomeModel, d_state: int, k: int, continuous: bool) -> int:
    """w's size, read off the first layer (it takes [s | a | w])."""
    return model.net[0].in_features - d_state - (1 if continuous else k)


def make_hipmdp_policy(task: str, p):
    """d3rlpy's actor-critic for HiP-MDP's policy on [s | w]: TD3+BC (continuous, actions already in
    [−1, 1]) or discrete SAC, with the baselines' MLP encoders and a standardising observation scaler."""
    d3rlpy = require_d3rlpy()
    from d3rlpy.models.encoders import VectorEncoderFactory
    from d3rlpy.preprocessing import StandardObservationScaler

    enc = VectorEncoderFactory(hidden_units=list(p.hidden_units))
    common = {"batch_size": p.batch_size, "observation_scaler": StandardObservationScaler()}
    if get_spec(task).continuous:
        config = d3rlpy.algos.TD3PlusBCConfig(actor_encoder_factory=enc, critic_encoder_factory=enc, alpha=ALPHA_TD3BC,
                                              **common)
    else:
        config = d3rlpy.algos.DiscreteSACConfig(actor_encoder_factory=enc, critic_encoder_factory=enc, gamma=0.0,
                                                **common)
    return config.create(device=p.device)


def hipmdp_dataset(task: str, x: np.ndarray, data: dict):
    """d3rlpy's MDPDataset of single-step episodes on the observations ``x`` = [s | w] of ``data``."""
    d3rlpy = require_d3rlpy()
    spec = get_spec(task)
    n = len(data["reward"])
    space = d3rlpy.ActionSpace.CONTINUOUS if spec.continuous else d3rlpy.ActionSpace.DISCRETE
    actions = data["action"].reshape(n, 1).astype(np.float32) if spec.continuous else data["action"]
    return d3rlpy.dataset.MDPDataset(observations=x.astype(np.float32), actions=actions, rewards=data["reward"],
                                     terminals=np.ones(n, np.float32), action_space=space,
                                     action_size=action_size(task))


# --- the trained policy in a trial ------------------------------------------------------------------


class LatentPolicy:
    """A trained latent-context policy: :meth:`act` from the first frame's feature and the earlier attempts."""

    def __init__(self, algo: str, task: str, spec: ObservationSpec, cfg: dict, pearl: Pearl | None = None,
                 outcome: OutcomeModel | None = None, noise_var: float = 1.0, policy=None):
        self.algo, self.task, self.spec, self.cfg = algo, task, spec, cfg
        self.pearl, self.outcome, self.noise_var, self.policy = pearl, outcome, noise_var, policy

    def state(self, frame_feature: np.ndarray) -> np.ndarray:
        return self.spec.observation(frame_feature, None)[: self.spec.frame_components.shape[0]]

    def latent(self, frame_feature: np.ndarray, past: list[tuple]) -> np.ndarray:
        """The latent of the context ``past`` = [(guess, video PCA feature)] of the earlier attempts."""
        s = self.state(frame_feature)[None]
        d_item = action_size(self.task) + self.spec.history_dim
        ctx = (np.stack([context_item(self.task, g, h) for g, h in past])[None] if past
               else np.zeros((1, 1, d_item), np.float32))
        mask = np.ones((1, len(past)), np.float32) if past else np.zeros((1, 1), np.float32)
        if self.algo == "pearl_ac":
            with torch.no_grad():
                mean, _ = self.pearl.encoder.posterior(torch.as_tensor(ctx), torch.as_tensor(mask))
            return mean.numpy()[0]
        return infer_latents(self.outcome, self.noise_var, self.task, s, ctx, mask, int(self.cfg["infer_steps"]))[0]

    def act(self, frame_feature: np.ndarray, past: list[tuple]) -> dict:
        """The guess for the next attempt: guess, the network's raw output, whether it was clipped."""
        s, z = self.state(frame_feature)[None], self.latent(frame_feature, past)[None]
        if self.algo == "pearl_ac":
            with torch.no_grad():
                raw = self.pearl.ac.act(self.pearl.x(torch.as_tensor(s), torch.as_tensor(z))).numpy()
        else:
            raw = np.asarray(self.policy.predict(np.concatenate([s, z], 1).astype(np.float32)))
        guess, clipped = unscale_guess(self.task, raw)
        return {"guess": guess, "policy_output": float(np.asarray(raw, np.float64).reshape(-1)[0]), "clipped": clipped}


def save_latent(out: Path, algo: str, task: str, cfg: dict, pearl: Pearl | None = None,
                outcome: OutcomeModel | None = None, noise_var: float = 1.0, policy=None, dims: dict | None = None) -> None:
    """``<out>/latent.pt`` (networks and their sizes) and, for HiP-MDP, d3rlpy's ``policy.d3``."""
    out.mkdir(parents=True, exist_ok=True)
    blob = {"algo": algo, "task": task, "cfg": cfg, "dims": dims, "noise_var": noise_var,
            "pearl": None if pearl is None else pearl.state_dict(),
            "outcome": None if outcome is None else outcome.state_dict()}
    tmp = out / ".latent.pt.tmp"
    torch.save(blob, tmp)
    tmp.replace(out / "latent.pt")
    if policy is not None:
        tmp = out / ".policy.d3.tmp"
        policy.save(str(tmp))
        tmp.replace(out / "policy.d3")


def load_latent(out: Path, spec: ObservationSpec, device: str = "cpu") -> LatentPolicy:
    blob = torch.load(out / "latent.pt", weights_only=False)
    algo, task, cfg, dims = blob["algo"], blob["task"], blob["cfg"], blob["dims"]
    tspec = get_spec(task)
    hidden = list(cfg["hidden_units"])
    if algo == "pearl_ac":
        pearl = Pearl(dims["state"], dims["item"], action_size(task), tspec.continuous, cfg["latent_dim"], hidden)
        pearl.load_state_dict(blob["pearl"])
        return LatentPolicy(algo, task, spec, cfg, pearl=pearl.eval())
    outcome = OutcomeModel(dims["state"], action_size(task), tspec.continuous, cfg["latent_dim"], dims["history"], hidden)
    outcome.load_state_dict(blob["outcome"])
    policy = require_d3rlpy().load_learnable(str(out / "policy.d3"), device=device)
    return LatentPolicy(algo, task, spec, cfg, outcome=outcome.eval(), noise_var=blob["noise_var"], policy=policy)



# --- HiP-MDP-ISE and PEARL-ISE: the latent in place of ISE's Retrieval Module -------------------------


MAP_RIDGE = 1e-2
"""Ridge of the latent → state-embedding map, relative to the mean squared latent (so it does not
depend on the latent's scale)."""


@dataclasses.dataclass
class LatentEmbedding:
    """-ISE's belief (the paper's HiP-MDP-ISE / PEARL-ISE): the latent-context baseline's latent of the
    attempts so far, mapped into the planner's state-embedding space, ŝ = [z | 1] · W.

    ``W`` is fitted by ridge regression on the training objects (:func:`fit_latent_map`): for each, z is
    the latent of its own failed attempts (the context a trial would have after them: the policy's
    :meth:`LatentPolicy.latent`, PEARL's posterior mean, HiP-MDP's MAP w), the target its canonical state
    vector (what retrieval returns for it). So the latent replaces the retrieved embedding and the rest of
    ISE (generator, rejection, Action Module) is kept.
    """

    policy: LatentPolicy
    weights: np.ndarray  # (d_z + 1, D)
    fit: dict  # n objects, in-sample R², the latents' spread
    encoder: object = None  # E of the policy's first-frame feature (ise.baselines.policy builds it)
    retriever: object = None  # its history feature: a Retriever's query encoding (features)

    def frame_feature(self, rgb: np.ndarray) -> np.ndarray:
        """E(first frame) (D,) from the uint8 (H, W, 3) frame, as the policy's trials encode it."""
        return self.encoder.encode_frames(rgb[None])[0]

    def history(self, video: np.ndarray) -> np.ndarray:
        """A failed interaction (T, H, W, 3) uint8 → its PCA feature (k,), the policy's context feature."""
        return self.retriever.features(video[None])[0]

    def embed(self, frame_feature: np.ndarray, past: list[tuple]) -> np.ndarray:
        """ŝ (D,) from the first frame's feature and the earlier attempts ``past`` = [(guess, video PCA feature)]."""
        z = self.policy.latent(frame_feature, past)
        return (np.append(z, 1.0) @ self.weights).astype(np.float32)


def object_contexts(rows, emb: dict, n_frames: int) -> list[tuple[int, np.ndarray, list[tuple]]]:
    """Per training object with a success video, in ``emb["object_ids"]`` order: (its row there, its first
    frame's feature E(frame 0), its failed attempts [(guess, video PCA feature)] in attempt order)."""
    tspec = get_spec(rows["task"].iloc[0])
    frames = first_frame_features(np.asarray(emb["raw"]), n_frames)
    pca = np.asarray(emb["pca"], np.float32)
    rows = rows.reset_index(drop=True)
    by_object = {int(o): g.sort_values("attempt") for o, g in rows.groupby("object_id", sort=True)}
    train = np.asarray(emb["object_split"]) == "train"
    out = []
    for r, o in enumerate(np.asarray(emb["object_ids"]).astype(int)):
        if not train[r] or o not in by_object:
            continue
        grp = by_object[o]
        past = [(row["guess_value"] if tspec.continuous else row["guess"], pca[i])
                for i, row in grp.iterrows() if not row["success"]]
        out.append((r, frames[grp.index[0]], past))
    return out


def fit_latent_map(policy: LatentPolicy, rows, emb: dict, states: np.ndarray, ridge: float = MAP_RIDGE) -> LatentEmbedding:
    """Fit -ISE's map z → state vector on the training objects (:class:`LatentEmbedding`). ``rows``: the
    task's index rows (aligned with ``emb``'s episodes); ``states``: the model's state vectors per object
    (rows aligned with ``emb["object_ids"]``, :func:`ise.data.datamodule.model_states`)."""
    objects = object_contexts(rows, emb, policy.spec.n_frames)
    if len(objects) < 2:
        raise ValueError(f"{policy.task}: {len(objects)} training objects to fit the {policy.algo} latent map on (need 2)")
    z = np.stack([policy.latent(f, past) for _, f, past in objects]).astype(np.float64)
    y = np.asarray(states, np.float64)[[r for r, _, _ in objects]]
    x = np.concatenate([z, np.ones((len(z), 1))], axis=1)
    reg = ridge * float(np.mean(z**2) + 1e-12) * np.eye(x.shape[1])
    reg[-1, -1] = 0.0  # the intercept is not shrunk
    w = np.linalg.solve(x.T @ x + reg, x.T @ y)
    resid = ((x @ w - y) ** 2).sum()
    r2 = 1.0 - resid / max(float(((y - y.mean(axis=0)) ** 2).sum()), 1e-12)
    return LatentEmbedding(policy, w.astype(np.float32), {"n_objects": len(objects), "r2": float(r2),
                                                          "latent_std": float(z.std(axis=0).mean())})
