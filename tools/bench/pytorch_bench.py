#!/usr/bin/python3
"""PyTorch counterpart of the `bench` executable: the same models, shapes and JSON keys.

Models (float32): torch.nn.GRUCell loops (r, z, n gates like the C++ GRU), sampling-based residual
decoder (x_0 = known pose, y_t = x_t + W_o h_t + b_o, x_{t+1} = y_t), untied encoder / decoder, deep
variant with a residual middle GRU over the encoder states. Training iteration = zero_grad, forward,
MSE loss, backward, global-norm clipping at 5 (TF form), plain SGD step at 0.005.

Each case runs in a fresh Python process (this script re-invoked with --child CASE), so that its
"peak_rss_mb" (getrusage ru_maxrss of that process, torch import included) is its own, as the C++
bench's forked case processes report theirs; the top-level "peak_rss_mb" is the largest case's.

For a fair comparison run it with OpenBLAS (OpenMP build) and tcmalloc, as tools/bench/compare.sh
does:
  LD_LIBRARY_PATH=/usr/lib/x86_64-linux-gnu/openblas-openmp LD_PRELOAD=libtcmalloc_minimal.so.4 \
    /usr/bin/python3 tools/bench/pytorch_bench.py [--iterations N] [--threads N] [--only CASE,...]
    [--skip CASE,...] [--out FILE]
The C++ bench's pipeline cases (predict, logmel, bvh) and their options (--predict-minutes,
--bvh-frames, --temp-dir) are accepted and ignored, so that compare.sh can pass the same flags to both.
"""
import argparse
import json
import os
import resource
import subprocess
import sys
import time

import torch

B, H, AUDIO, MOTION, TE = 16, 1024, 27, 54, 200
CASES = {"shallow": ("speech_shallow", AUDIO, 20), "pretrain": ("motion_pretrain", MOTION, 15),
         "deep": ("speech_deep", AUDIO, 20)}
CPP_ONLY_CASES = ("predict", "logmel", "bvh", "subnormal")  # the C++ bench's pipeline cases: nothing to compare


class Seq2Seq(torch.nn.Module):
    def __init__(self, arrangement, input_dim, decoder_steps):
        super().__init__()
        self.deep = arrangement == "speech_deep"
        self.steps = decoder_steps
        self.enc = torch.nn.GRUCell(input_dim, H)
        if self.deep:
            self.mid = torch.nn.GRUCell(H, H)
        self.dec = torch.nn.GRUCell(MOTION, H)
        self.out = torch.nn.Linear(H, MOTION)
        with torch.no_grad():
            self.out.weight.uniform_(-0.04, 0.04)
            self.out.bias.uniform_(-0.04, 0.04)

    def forward(self, x, pose):  # x: B x TE x D, pose: B x MOTION
        h = x.new_zeros(x.shape[0], H)
        states = []
        for t in range(x.shape[1]):
            h = self.enc(x[:, t], h)
            if self.deep:
                states.append(h)
        if self.deep:
            m = x.new_zeros(x.shape[0], H)
            for e in states:
                m = self.mid(e, m)
            h = states[-1] + m
        inp, preds = pose, []
        for _ in range(self.steps):
            h = self.dec(inp, h)
            y = inp + self.out(h)
            preds.append(y)
            inp = y
        return torch.stack(preds, dim=1)


def gru_flops(b, steps, d, hidden, backward, input_grad):
    n = b * steps
    f = 2 * n * d * 3 * hidden + 2 * n * hidden * 3 * hidden
    if backward:
        f += 2 * n * 3 * hidden * hidden * 2 + 2 * n * 3 * hidden * d + (2 * n * 3 * hidden * d if input_grad else 0)
    return f


def model_flops(arrangement, input_dim, steps, b, backward):
    f = gru_flops(b, TE, input_dim, H, backward, False)
    if arrangement == "speech_deep":
        f += gru_flops(b, TE, H, H, backward, True)
    f += gru_flops(b, steps, MOTION, H, backward, True)
    f += 2.0 * b * steps * H * MOTION * (3 if backward else 1)
    return f


def time_it(iterations, fn):
    fn()
    times = []
    for _ in range(iterations):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return sum(times) / len(times), min(times)


def peak_rss_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def sgemm_gflops(n=2048):
    a, b = torch.rand(n, n), torch.rand(n, n)
    torch.mm(a, b)
    best = min(time_it_once(lambda: torch.mm(a, b)) for _ in range(3))
    return 2.0 * n ** 3 / best / 1e9


def time_it_once(fn):
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def run_case(name, iterations):
    arrangement, input_dim, steps = CASES[name]
    torch.manual_seed(1)
    model = Seq2Seq(arrangement, input_dim, steps)
    x = torch.rand(B, TE, input_dim) * 2 - 1
    pose = torch.rand(B, MOTION) * 2 - 1
    target = torch.rand(B, steps, MOTION) * 2 - 1
    params = list(model.parameters())
    state = {}

    def train():
        for p in params:
            p.grad = None
        loss = ((model(x, pose) - target) ** 2).mean()
        loss.backward()
        norm = torch.sqrt(sum((p.grad ** 2).sum() for p in params)).item()
        scale = 5.0 / max(norm, 5.0)  # TF clip_by_global_norm
        with torch.no_grad():
            for p in params:
                p.add_(p.grad, alpha=-0.005 * scale)
        state["loss"] = loss.item()

    train_mean, train_best = time_it(iterations, train)
    with torch.no_grad():
        infer16, _ = time_it(iterations, lambda: model(x, pose))
        infer1, _ = time_it(iterations, lambda: model(x[:1], pose[:1]))
    flops = model_flops(arrangement, input_dim, steps, B, True)
    print(f"{name}: train {train_mean:.4f} s/iter (best {train_best:.4f}), infer B16 {infer16:.4f} s, "
          f"B1 {infer1:.4f} s", file=sys.stderr)
    return {"arrangement": arrangement, "batch": B, "hidden": H, "encoder_steps": TE, "decoder_steps": steps,
            "parameters": sum(p.numel() for p in params), "train_s_per_iter": train_mean,
            "train_s_per_iter_best": train_best, "train_gflop_per_iter": flops / 1e9,
            "train_gflops": flops / train_mean / 1e9, "infer_b16_s": infer16,
            "infer_b16_gflops": model_flops(arrangement, input_dim, steps, B, False) / infer16 / 1e9,
            "infer_b1_s": infer1, "final_loss": state["loss"], "peak_rss_mb_so_far": peak_rss_mb()}


def case_list(text):
    names = [n for n in text.split(",") if n]
    for n in names:
        if n not in CASES and n not in CPP_ONLY_CASES:
            raise argparse.ArgumentTypeError(f"unknown case '{n}' (expected {', '.join(list(CASES) + list(CPP_ONLY_CASES))})")
    return names


def set_threads(threads):
    torch.set_num_threads(threads if threads > 0 else os.cpu_count())


def set_flush(flush):
    # The same advantage as the C++ side (nn.flush_denormals): FTZ + DAZ in PyTorch's threads.
    return torch.set_flush_denormal(flush)


def run_child(name, args):
    """Runs one case in a fresh interpreter; returns its JSON with the child's own peak RSS."""
    command = [sys.executable, os.path.abspath(__file__), "--child", name, "--iterations", str(args.iterations),
               "--threads", str(args.threads)] + (["--no-flush-denormals"] if args.no_flush_denormals else [])
    done = subprocess.run(command, stdout=subprocess.PIPE, check=False)
    if done.returncode != 0:
        sys.exit(f"pytorch_bench.py: case '{name}' failed with exit code {done.returncode}")
    return json.loads(done.stdout)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=5)
    parser.add_argument("--threads", type=int, default=0, help="0 = all cores")
    parser.add_argument("--only", type=case_list, default=[], help="comma-separated cases")
    parser.add_argument("--skip", type=case_list, default=[], help="comma-separated cases")
    parser.add_argument("--out")
    parser.add_argument("--child", choices=sorted(CASES), help=argparse.SUPPRESS)
    parser.add_argument("--no-flush-denormals", action="store_true",
                        help="keep subnormal floats (torch.set_flush_denormal(False))")
    for ignored in ("--predict-minutes", "--bvh-frames", "--temp-dir"):
        parser.add_argument(ignored, help="C++ bench only; ignored")
    args = parser.parse_args()
    set_threads(args.threads)
    flushing = set_flush(not args.no_flush_denormals)
    if args.child:
        case = run_case(args.child, args.iterations)
        case["peak_rss_mb"] = peak_rss_mb()
        print(json.dumps(case))
        return
    result = {"implementation": "pytorch-" + torch.__version__, "threads": torch.get_num_threads(),
              "float_mode": {"supported": flushing or args.no_flush_denormals,
                             "flush_denormals": flushing},
              "sgemm_gflops": sgemm_gflops(), "cases": {}}
    for name in CASES:
        if (args.only and name not in args.only) or name in args.skip:
            continue
        result["cases"][name] = run_child(name, args)
    result["peak_rss_mb"] = max((c["peak_rss_mb"] for c in result["cases"].values()), default=0.0)
    text = json.dumps(result, indent=2, sort_keys=True) + "\n"
    print(text, end="")
    if args.out:
        with open(args.out, "w") as f:
            f.write(text)


if __name__ == "__main__":
    main()
