#!/usr/bin/env python3
"""PyTorch peer of bench_nn: the five reference networks (nn/configs/*.json) forward and
forward+backward+Adam on the CPU, on the same sizes and batches as bench/nn.cpp.

Same networks as nn::Mlp: frequency encoding [x, sin(2^0 x), cos(2^0 x), ...] (no pi), weight
normalisation (torch.nn.utils.weight_norm, per output row), Softplus(beta=100), skip layers
cat(h, encoded)/sqrt(2), sigmoid output where the config says so; Adam lr 1e-3. 2^18 points run
as batches of 2^15 with the gradients accumulated, then one Adam step, as bench_nn does.
Writes JSON rows {"key": "<net> <forward|train> 2^k", "ms": median} that bench_nn reads from
bench/results/nn_torch.json (or $CTRLAVATAR_NN_TORCH_JSON) and puts beside its own rows.

  python3 bench/peers/torch_mlp.py [--threads 2] [--quick] [--repeats 3] [--device cpu|cuda] [--out FILE]

--device cuda runs the same networks on the GPU (tools/device-check.sh: the MLP peer there); each
timed call ends with torch.cuda.synchronize(), so the times are the GPU's work, not its queueing.

torch from PyPI (pip install torch) or Debian's python3-torch with libopenblas0-pthread.
"""
import argparse
import json
import math
import os
import statistics
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
NETS = ["skinning", "occupancy", "f_delta", "colour", "f_cond"]
BATCH = 1 << 15


def build(torch, cfg):
    nn = torch.nn
    freqs = cfg.get("encoding", {}).get("frequencies", 0) if cfg.get("encoding", {}).get("type") == "frequency" else 0
    d0 = cfg["input"] * (1 + 2 * freqs)
    hidden, layers, skip = cfg["hidden"], cfg["layers"], set(cfg.get("skip", []))
    dims = [d0] + [hidden] * layers + [cfg["output"]]
    wn = cfg.get("weight_norm", False)
    act = cfg.get("activation", {"type": "softplus", "beta": 100})
    if isinstance(act, str):
        act = {"type": act}
    beta = act.get("beta", 100.0)

    class Mlp(nn.Module):
        def __init__(self):
            super().__init__()
            self.lins = nn.ModuleList()
            for l in range(len(dims) - 1):
                out = dims[l + 1] - d0 if (l + 1) in skip else dims[l + 1]
                lin = nn.Linear(dims[l], out)
                self.lins.append(nn.utils.weight_norm(lin) if wn else lin)
            self.act = nn.Softplus(beta=beta) if act["type"] == "softplus" else nn.ReLU()
            self.sigmoid = cfg.get("output_activation", "identity") == "sigmoid"

        def forward(self, x):
            if freqs:
                parts = [x]
                for f in range(freqs):
                    parts += [torch.sin((2.0 ** f) * x), torch.cos((2.0 ** f) * x)]
                x = torch.cat(parts, dim=-1)
            e, h = x, x
            for l, lin in enumerate(self.lins):
                if l in skip:
                    h = torch.cat([h, e], dim=-1) / math.sqrt(2.0)
                h = lin(h)
                if l + 1 < len(self.lins):
                    h = self.act(h)
            return torch.sigmoid(h) if self.sigmoid else h

    return Mlp()


def median_ms(fn, warmup, repeats):
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--warmup", type=int, default=1)
    ap.add_argument("--out", default=os.path.join(ROOT, "bench", "results", "nn_torch.json"))
    ap.add_argument("--nets", default=",".join(NETS))
    ap.add_argument("--device", default="cpu", help="cpu or cuda")
    args = ap.parse_args()
    try:
        import torch
    except ImportError:
        print("torch_mlp.py: torch is not installed (pip install torch, or apt-get install python3-torch "
              "libopenblas0-pthread)", file=sys.stderr)
        return 2
    torch.set_num_threads(args.threads)
    torch.manual_seed(42)
    device = torch.device(args.device)
    if device.type == "cuda" and not torch.cuda.is_available():
        print("torch_mlp.py: --device cuda but torch sees no CUDA device", file=sys.stderr)
        return 2
    sync = torch.cuda.synchronize if device.type == "cuda" else (lambda: None)
    sizes = [1 << 12] if args.quick else [1 << 16, 1 << 18]
    rows = []
    for name in args.nets.split(","):
        with open(os.path.join(ROOT, "nn", "configs", name + ".json")) as f:
            cfg = json.load(f)
        net = build(torch, cfg).to(device)
        opt = torch.optim.Adam(net.parameters(), lr=1e-3)
        for P in sizes:
            B = min(P, BATCH)
            g = torch.Generator().manual_seed(7)
            xs = [(torch.rand(B, cfg["input"], generator=g) * 2 - 1).to(device) for _ in range(P // B)]
            dy = ((torch.rand(B, cfg["output"], generator=g) * 2 - 1) * 1e-3).to(device)

            def fwd():
                with torch.no_grad():
                    for x in xs:
                        net(x)
                sync()

            def train():
                opt.zero_grad(set_to_none=False)
                for x in xs:
                    net(x).backward(dy)
                opt.step()
                sync()

            k = int(math.log2(P))
            # Every size runs the same batch shape: the first size warms up the later ones.
            warm = args.warmup if P == sizes[0] else 0
            f_ms = median_ms(fwd, warm, args.repeats)
            t_ms = median_ms(train, warm, args.repeats)
            rows.append({"key": f"{name} forward 2^{k}", "ms": f_ms})
            rows.append({"key": f"{name} train 2^{k}", "ms": t_ms})
            print(f"{name:10s} 2^{k}: forward {f_ms:9.2f} ms  fwd+bwd+Adam {t_ms:9.2f} ms", flush=True)
    out = {"torch": torch.__version__, "threads": torch.get_num_threads(), "batch": BATCH, "device": str(device),
           "device_name": torch.cuda.get_device_name(device) if device.type == "cuda" else "cpu",
           "blas": torch.__config__.show().splitlines()[0] if hasattr(torch, "__config__") else "", "rows": rows}
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    tmp = args.out + ".tmp"
    with open(tmp, "w") as f:
        json.dump(out, f, indent=1)
    os.replace(tmp, args.out)
    print("wrote", args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
