#!/usr/bin/env python3
"""A straightforward PyTorch (CPU, one thread) reference of engram's RL-LSTM learning step.

Same network and update as plugins/rl-lstm (paper eq. 4-11): LSTM with forget gates, one
memory cell per block, standard hidden units, linear outputs A(s, a_k); Advantage learning
with eligibility traces over LSTM's truncated RTRL. Autograd computes every local derivative
each step; the RTRL partials of the cell states are carried by hand (autograd has no forward
mode through time with the recurrent paths cut).

One iteration = one event step with its update (forward, partials, traces, weight update).

    python benches/pytorch/rl_lstm_ref.py --bench [--iterations 20000]
    python benches/pytorch/rl_lstm_ref.py --check trace.json   # against the Rust learner

The trace comes from `cargo run --release -p engram-rl-lstm --example reference_trace`.
Not part of CI (the torch wheel is large); set up with
    python3 -m venv /work/targets/venv-torch && /work/targets/venv-torch/bin/pip install torch
"""
import argparse
import json
import random
import sys
import time

import torch

torch.set_num_threads(1)
torch.set_grad_enabled(True)


class RlLstmRef:
    """Rows of the weight matrix: [in x C | forget x C | cell x C | out x C | hidden x H | outputs x K],
    columns: [x | y_c(t-1) | y_h(t-1) | 1] (the output rows see [x | y_c(t) | y_h(t) | 1])."""

    def __init__(self, n_in, cells, hidden, n_out, weights, alpha, gamma, lam, kappa):
        self.n_in, self.C, self.H, self.K = n_in, cells, hidden, n_out
        self.U = n_in + cells + hidden + 1
        w = torch.tensor(weights, dtype=torch.float32).reshape(4 * cells + hidden + n_out, self.U)
        C, H = cells, hidden
        self.params = [w[i * C:(i + 1) * C].clone().requires_grad_() for i in range(4)]
        self.params.append(w[4 * C:4 * C + H].clone().requires_grad_())
        self.params.append(w[4 * C + H:].clone().requires_grad_())
        self.alpha, self.gamma, self.lam, self.kappa = alpha, gamma, lam, kappa
        self.begin_episode()

    def weights(self):
        return torch.cat([p.detach() for p in self.params]).reshape(-1).tolist()

    def begin_episode(self):
        self.yc = torch.zeros(self.C)
        self.yh = torch.zeros(self.H)
        self.z = torch.zeros(self.C)
        self.P = torch.zeros(3, self.C, self.U)  # dz_j/dw for the in, forget, cell rows
        self.e = [torch.zeros_like(p) for p in self.params]
        self.pending = None

    def td(self, v, a, r, v_next):
        return v + (r + self.gamma * v_next - v) / self.kappa - a

    def learn(self, category, feasible, action, reward, terminal):
        W_in, W_fg, W_c, W_og, W_h, W_o = self.params
        x = torch.zeros(self.n_in)
        x[category] = 1.0
        one = torch.ones(1)
        # Recurrent inputs and the previous cell state are constants: the recurrent paths cut.
        u = torch.cat([x, self.yc, self.yh, one])
        y_in = torch.sigmoid(W_in @ u)
        y_fg = torch.sigmoid(W_fg @ u)
        g = 4.0 * torch.sigmoid(W_c @ u) - 2.0
        y_out = torch.sigmoid(W_og @ u)
        y_h = torch.sigmoid(W_h @ u)
        z = y_fg * self.z + y_in * g
        # Cut the graph at z so dA/dz and the one-step gradients come separately.
        zc = z.detach().requires_grad_()
        y_c = y_out * (2.0 * torch.sigmoid(zc) - 1.0)
        v = torch.cat([x, y_c, y_h, one])
        A = W_o @ v
        # Row j of W_in/W_fg/W_c reaches only z_j, so d(sum z)/dW holds each row's local partial.
        local = torch.autograd.grad(z.sum(), [W_in, W_fg, W_c], retain_graph=True)
        self.P = y_fg.detach()[None, :, None] * self.P + torch.stack(local)
        gz, g_og, g_h, g_o = torch.autograd.grad(A[action], [zc, W_og, W_h, W_o])
        grads = list(gz[None, :, None] * self.P) + [g_og, g_h, g_o]
        values = A.detach()
        feas = [k for k in range(self.K) if feasible & (1 << k)]
        v_t = max(values[k].item() for k in feas)
        a_t = values[action].item()
        completed = 0.0
        with torch.no_grad():
            if self.pending is not None:
                pv, pa, pr = self.pending
                completed = self.td(pv, pa, pr, v_t)
                for p, e in zip(self.params, self.e):
                    p.add_(e, alpha=self.alpha * completed)
            decay = self.gamma * self.lam
            for e, gr in zip(self.e, grads):
                e.mul_(decay).add_(gr)
            if terminal:
                completed = self.td(v_t, a_t, reward, 0.0)
                for p, e in zip(self.params, self.e):
                    p.add_(e, alpha=self.alpha * completed)
                self.pending = None
            else:
                self.pending = (v_t, a_t, reward)
        self.yc, self.yh, self.z = y_c.detach(), y_h.detach(), z.detach()
        return values.tolist(), completed


def check(path):
    t = json.load(open(path))
    net = RlLstmRef(t["n_in"], t["cells"], t["hidden"], t["n_out"], t["weights"],
                    t["alpha"], t["gamma"], t["lambda"], t["kappa"])
    episode = None
    worst = 0.0
    for s in t["steps"]:
        if s["episode"] != episode:
            episode = s["episode"]
            net.begin_episode()
        values, td = net.learn(s["category"], s["feasible"], s["action"], s["reward"], s["terminal"])
        worst = max(worst, abs(td - s["td"]) / (1 + abs(s["td"])),
                    *(abs(a - b) / (1 + abs(b)) for a, b in zip(values, s["values"])))
    w_err = max(abs(a - b) for a, b in zip(net.weights(), t["final_weights"]))
    print(f"{len(t['steps'])} steps: worst relative difference in values/TD {worst:.2e}, "
          f"final weights max |diff| {w_err:.2e}")
    ok = worst < 1e-4 and w_err < 1e-5
    print("MATCH" if ok else "MISMATCH")
    return 0 if ok else 1


def bench(iterations, cells, hidden):
    n_in, n_out, episode_len = 8, 3, 10
    rnd = random.Random(1)
    U = n_in + cells + hidden + 1
    rows = 4 * cells + hidden + n_out
    weights = [rnd.uniform(-0.3, 0.3) for _ in range(rows * U)]
    net = RlLstmRef(n_in, cells, hidden, n_out, weights, 0.01, 0.95, 0.8, 0.2)
    stream = []
    for i in range(iterations + 1000):
        terminal = i % episode_len == episode_len - 1
        stream.append((rnd.randrange(n_in), rnd.randrange(n_out),
                       rnd.choice([1.0, -0.5]) if terminal else 0.0, terminal))

    def run(steps):
        for i, (cat, act, r, term) in enumerate(steps):
            if i % episode_len == 0:
                net.begin_episode()
            net.learn(cat, 0b111, act, r, term)

    run(stream[:1000])  # warm-up
    start, cpu_start = time.perf_counter(), time.process_time()
    run(stream[1000:])
    dt, cpu = time.perf_counter() - start, time.process_time() - cpu_start
    print(f"torch {torch.__version__}, 1 thread, cells {cells}, hidden {hidden}, 8 one-hot inputs, "
          f"3 actions: {iterations} iterations in {dt:.2f} s wall = {iterations / dt:.0f} iterations/s "
          f"({dt / iterations * 1e6:.0f} us/iteration); CPU time {cpu / iterations * 1e6:.0f} us/iteration "
          f"= {iterations / cpu:.0f} iterations/s")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--check", metavar="TRACE_JSON")
    ap.add_argument("--bench", action="store_true")
    ap.add_argument("--iterations", type=int, default=20000)
    ap.add_argument("--cells", type=int, default=4)
    ap.add_argument("--hidden", type=int, default=3)
    a = ap.parse_args()
    if a.check:
        return check(a.check)
    if a.bench:
        bench(a.iterations, a.cells, a.hidden)
        return 0
    ap.print_help()
    return 2


if __name__ == "__main__":
    sys.exit(main())
