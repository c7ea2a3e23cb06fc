"""Representation metrics of the paper's analysis (appendix, Eq. "repdist") and their correlation with scores.

phi_i is the critic encoder's representation of observation x_i, phi_i' that of the next observation, and
V_i = max_a Critic(phi_i, a). With N samples:

* Dynamic Awareness = (sum_i ||phi_i - phi_j|| - sum_i ||phi_i - phi_i'||) / sum_i ||phi_i - phi_j||,
  j ~ U(1, N) drawn once per i;
* Diversity = 1 - 1/N^2 sum_{i,j} min((d_v,ij / max d_v) / (d_s,ij / max d_s + 1e-2), 1), with
  d_s,ij = ||phi_i - phi_j|| and d_v,ij = |V_i - V_j| (all N^2 pairs, the diagonal included);
* Orthogonality = 1 - 2 / (N (N - 1)) sum_{i<j} |<phi_i, phi_j>| / (||phi_i|| ||phi_j||);
* state-prediction MSE: a two-layer MLP regresses the system state from phi on the training runs and is
  scored (MSE) on a held-out run.

The paper extends the metrics from discrete to continuous actions without saying how max_a is taken; here
it is the largest min(Q1, Q2) over the policy's deterministic action and ``num_action_samples`` uniform
actions. Pairwise sums run in blocks, so N = 62,500 needs no N x N matrix.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence

import numpy as np
import torch
import torch.nn.functional as F

from sslrl_core.losses.base import two_layer_mlp

METRICS = ("dynamic_awareness", "orthogonality", "diversity", "prediction_mse")
_BLOCK = 2048


def _blocks(n: int, size: int = _BLOCK) -> Iterator[slice]:
    for start in range(0, n, size):
        yield slice(start, min(start + size, n))


def dynamic_awareness(phi: torch.Tensor, phi_next: torch.Tensor, partner: torch.Tensor | None = None,
                      generator: torch.Generator | None = None) -> float:
    """``partner[i]`` is the random j of sample i (drawn uniformly from all N when not given)."""
    phi, phi_next = phi.double(), phi_next.double()
    n = phi.shape[0]
    if partner is None:
        partner = torch.randint(0, n, (n,), generator=generator)
    far = (phi - phi[partner]).norm(dim=1).sum()
    near = (phi - phi_next).norm(dim=1).sum()
    if far == 0:
        raise ValueError("dynamic awareness is undefined: every representation is identical")
    return float((far - near) / far)


def orthogonality(phi: torch.Tensor) -> float:
    phi = phi.double()
    n = phi.shape[0]
    if n < 2:
        raise ValueError("orthogonality needs at least two samples")
    unit = F.normalize(phi, dim=1)
    total = 0.0
    for rows in _blocks(n):
        total += float((unit[rows] @ unit.T).abs().sum())
    off_diagonal = (total - float(unit.norm(dim=1).pow(2).sum())) / 2  # |cos(phi_i, phi_i)| = 1 on the diagonal
    return 1.0 - 2.0 * off_diagonal / (n * (n - 1))


def diversity(phi: torch.Tensor, values: torch.Tensor) -> float:
    phi, values = phi.double(), values.double().reshape(-1)
    n = phi.shape[0]
    max_ds = max(float(torch.cdist(phi[rows], phi).max()) for rows in _blocks(n))
    max_dv = float(values.max() - values.min())
    if max_ds == 0:
        raise ValueError("diversity is undefined: every representation is identical")
    if max_dv == 0:
        return 1.0  # every ratio is 0: all states share one value
    total = 0.0
    for rows in _blocks(n):
        ds = torch.cdist(phi[rows], phi) / max_ds
        dv = (values[rows, None] - values[None, :]).abs() / max_dv
        total += float(torch.clamp(dv / (ds + 1e-2), max=1.0).sum())
    return 1.0 - total / (n * n)


def pearson(x: Sequence[float], y: Sequence[float]) -> float:
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    if x.shape != y.shape or x.size < 2:
        raise ValueError("pearson needs two equally long sequences of at least two values")
    dx, dy = x - x.mean(), y - y.mean()
    denominator = np.sqrt((dx * dx).sum() * (dy * dy).sum())
    if denominator == 0:
        return float("nan")  # a constant sequence has no correlation
    return float((dx * dy).sum() / denominator)


def correlation_table(records: Sequence[dict[str, float]], score_key: str = "score",
                      metrics: Sequence[str] = METRICS) -> dict[str, float]:
    """Pearson r between the scores and each metric across checkpoints (the paper's Table "pearson")."""
    scores = [r[score_key] for r in records]
    return {m: pearson(scores, [r[m] for r in records]) for m in metrics if all(m in r for r in records)}


def state_prediction_mse(train_phi: torch.Tensor, train_state: torch.Tensor, test_phi: torch.Tensor,
                         test_state: torch.Tensor, *, hidden_dim: int = 256, epochs: int = 50,
                         batch_size: int = 256, lr: float = 1e-3, seed: int = 0) -> float:
    """Test MSE of a two-layer MLP (Linear, ReLU, Linear) trained with MSE to map phi to the state."""
    generator = torch.Generator().manual_seed(seed)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        model = two_layer_mlp(train_phi.shape[1], hidden_dim, train_state.shape[1])
    optimizer = torch.optim.Adam(model.parameters(), lr=lr)
    x, y = train_phi.float(), train_state.float()
    for _ in range(epochs):
        order = torch.randperm(x.shape[0], generator=generator)
        for rows in _blocks(x.shape[0], batch_size):
            idx = order[rows]
            loss = F.mse_loss(model(x[idx]), y[idx])
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
    with torch.no_grad():
        return float(F.mse_loss(model(test_phi.float()), test_state.float()))


# --- features of a pixel SAC agent ---------------------------------------------------------------------
@torch.no_grad()
def encode(agent, obs: np.ndarray, batch_size: int = 256) -> torch.Tensor:
    """phi of uint8 observations: the critic encoder on the evaluation view (the centre crop)."""
    out = []
    for rows in _blocks(len(obs), batch_size):
        view = agent.rl_aug.eval_view(torch.from_numpy(np.ascontiguousarray(obs[rows])))
        out.append(agent.critic.encoder(view.to(agent.device).float().div_(255.0)).cpu())
    return torch.cat(out)


@torch.no_grad()
def state_values(agent, obs: np.ndarray, phi: torch.Tensor, num_action_samples: int = 64, seed: int = 0,
                 batch_size: int = 256) -> torch.Tensor:
    """max_a min(Q1, Q2)(phi, a) over the deterministic policy action and uniform random actions."""
    generator = torch.Generator().manual_seed(seed)
    out = []
    for rows in _blocks(len(obs), batch_size):
        view = agent.rl_aug.eval_view(torch.from_numpy(np.ascontiguousarray(obs[rows])))
        x = view.to(agent.device).float().div_(255.0)
        policy_action, _, _ = agent.actor(x, deterministic=True)
        z = phi[rows].to(agent.device)
        b, d = z.shape[0], policy_action.shape[1]
        random_actions = torch.rand(b, num_action_samples, d, generator=generator).mul_(2).sub_(1).to(agent.device)
        actions = torch.cat([policy_action[:, None], random_actions], dim=1)  # (B, K + 1, A)
        q1, q2 = agent.critic.from_features(z[:, None].expand(-1, actions.shape[1], -1).reshape(-1, z.shape[1]),
                                            actions.reshape(-1, d))
        out.append(torch.min(q1, q2).view(b, -1).max(dim=1).values.cpu())
    return torch.cat(out)
