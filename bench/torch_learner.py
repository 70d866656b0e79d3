"""PyTorch CPU reference for `hammerlab bench-learner` (src/bench_learner.rs).

Same networks (actor 39→256→256→4 tanh, fixed σ 0.1; N critics
concat(obs,act)→256→LN→ReLU→256→LN→ReLU→1, orthogonal init, zero bias), same
update per agent step: `utd` critic updates (a′ ~ π(s′) clip 0.3, y = r + γⁿ·min of
two distinct random target critics, Σ_i MSE, Adam 1e-4, EMA τ 0.005), one actor
update (−mean_i Q_i(s, π(s))), half a BC step (−log π(a|s)); replay sampling from
in-memory arrays included. Reports medians in the same format.

    python3 -m venv /tmp/venv-torch && /tmp/venv-torch/bin/pip install -r bench/requirements.txt
    /tmp/venv-torch/bin/python bench/torch_learner.py --rounds 5 [--freeze-critic]

--freeze-critic turns off critic-parameter gradients inside the actor loss (what the
Rust learner does); without it the actor loss also fills the critics' .grad, as the
course's DrQ-v2-style code does.
"""
import argparse
import math
import time

import torch
import torch.nn as nn

OBS, ACT, BATCH, STD, CLIP, TAU = 39, 4, 256, 0.1, 0.3, 0.005


def ortho(m):
    if isinstance(m, nn.Linear):
        nn.init.orthogonal_(m.weight.data)
        m.bias.data.fill_(0.0)


class Actor(nn.Module):
    def __init__(self, hidden):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(OBS, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(),
                                 nn.Linear(hidden, ACT))
        self.apply(ortho)

    def forward(self, obs):
        return torch.tanh(self.net(obs))


def critic(hidden):
    c = nn.Sequential(nn.Linear(OBS + ACT, hidden), nn.LayerNorm(hidden), nn.ReLU(), nn.Linear(hidden, hidden),
                      nn.LayerNorm(hidden), nn.ReLU(), nn.Linear(hidden, 1))
    c.apply(ortho)
    return c


def sample(mu, std, clip):
    """DrQ-v2 TruncatedNormal.sample: clipped noise, straight-through clamp."""
    eps = torch.randn_like(mu) * std
    if clip is not None:
        eps = torch.clamp(eps, -clip, clip)
    x = mu + eps
    c = torch.clamp(x, -1.0 + 1e-6, 1.0 - 1e-6)
    return x - x.detach() + c.detach()


def log_prob(mu, std, a):
    return -((a - mu) ** 2) / (2 * std * std) - math.log(std) - 0.5 * math.log(2 * math.pi)


class Replay:
    def __init__(self, n, seed):
        g = torch.Generator().manual_seed(seed)
        self.obs = torch.rand(n, OBS, generator=g) * 2 - 1
        self.next_obs = torch.rand(n, OBS, generator=g) * 2 - 1
        self.act = torch.rand(n, ACT, generator=g) * 2 - 1
        self.rew = torch.rand(n, 1, generator=g)
        self.disc = torch.full((n, 1), 0.99 ** 3)
        self.n = n

    def sample(self):
        i = torch.randint(0, self.n, (BATCH,))
        return self.obs[i], self.act[i], self.rew[i], self.next_obs[i], self.disc[i]


class Learner:
    def __init__(self, n, hidden, freeze):
        self.actor = Actor(hidden)
        self.critics = nn.ModuleList([critic(hidden) for _ in range(n)])
        self.targets = nn.ModuleList([critic(hidden) for _ in range(n)])
        self.targets.load_state_dict(self.critics.state_dict())
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=1e-4)
        self.critic_opt = torch.optim.Adam(self.critics.parameters(), lr=1e-4)
        self.freeze = freeze
        self.n = n

    def update_critic(self, obs, act, rew, next_obs, disc):
        with torch.no_grad():
            na = sample(self.actor(next_obs), STD, CLIP)
            i, j = torch.randperm(self.n)[:2].tolist()
            x = torch.cat([next_obs, na], 1)
            y = rew + disc * torch.min(self.targets[i](x), self.targets[j](x))
        x = torch.cat([obs, act], 1)
        loss = sum(nn.functional.mse_loss(q(x), y) for q in self.critics)
        self.critic_opt.zero_grad(set_to_none=True)
        loss.backward()
        self.critic_opt.step()
        with torch.no_grad():
            for p, tp in zip(self.critics.parameters(), self.targets.parameters()):
                tp.data.lerp_(p.data, TAU)
        return loss.item()

    def update_actor(self, obs):
        if self.freeze:
            self.critics.requires_grad_(False)
        a = sample(self.actor(obs), STD, CLIP)
        x = torch.cat([obs, a], 1)
        loss = -torch.stack([q(x) for q in self.critics]).mean()
        self.actor_opt.zero_grad(set_to_none=True)
        loss.backward()
        self.actor_opt.step()
        if self.freeze:
            self.critics.requires_grad_(True)
        return loss.item()

    def update_bc(self, obs, act):
        loss = -log_prob(self.actor(obs), STD, act).sum(-1).mean()
        self.actor_opt.zero_grad(set_to_none=True)
        loss.backward()
        self.actor_opt.step()
        return loss.item()


def time_agent_step(n, utd, rounds, steps, freeze):
    l = Learner(n, 256, freeze)
    replay, demos = Replay(10_000, 1), Replay(800, 2)

    def pair():
        for s in range(2):
            for _ in range(utd):
                l.update_critic(*replay.sample())
            l.update_actor(replay.sample()[0])
            if s == 0:
                o, a, *_ = demos.sample()
                l.update_bc(o, a)

    pair()
    times = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(steps):
            pair()
        times.append((time.perf_counter() - t0) / (2 * steps))
    return sorted(times)[len(times) // 2]


def time_act(rounds):
    actor = Actor(256)
    obs = torch.rand(1, OBS)
    times = []
    with torch.no_grad():
        for _ in range(rounds):
            t0 = time.perf_counter()
            for _ in range(1000):
                sample(actor(obs), STD, None).numpy()
            times.append((time.perf_counter() - t0) / 1000)
    return sorted(times)[len(times) // 2]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--freeze-critic", action="store_true")
    args = ap.parse_args()
    torch.manual_seed(1)
    torch.set_num_threads(args.threads)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, freeze_critic={args.freeze_critic}; "
          f"median of {args.rounds} rounds")
    for n, utd, steps in [(2, 1, 20), (10, 5, 4)]:
        t = time_agent_step(n, utd, args.rounds, steps, args.freeze_critic)
        print(f"agent step N={n:<2} UTD={utd}               {t * 1e3:8.2f} ms")
    print(f"actor act batch 1              {time_act(args.rounds) * 1e6:8.2f} us")


if __name__ == "__main__":
    main()
