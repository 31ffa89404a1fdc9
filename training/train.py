"""Trains the dense detector (RGB or RGB-D) on `sharpy synth export` folders, resumably.

Loss (per batch):
  * cross-entropy over the 3-class mask (background / left / right) at every pixel (mask and side),
  * a soft Dice loss on the left and right classes (``--dice-weight``): hands cover a few percent
    of the pixels, and Dice is the differentiable stand-in for the per-hand IoU target, and
  * the paper's smooth L1 on the correspondence image F, only inside the ground-truth hand mask
    (mean over hand pixels and channels), weighted by ``--f-weight``.

AdamW with a linear warm-up to a constant learning rate, and an exponential moving average (EMA)
of the weights, which is what is evaluated: a constant rate keeps training resumable without a
schedule tied to one sitting's length. A model to ship comes from a cooldown branch
(``--cooldown-from STABLE --cooldown-steps N``, the "warmup-stable-decay" schedule): it starts from
the stable state's last.pt, decays the rate linearly to zero over N steps and writes its own state
folder, so the stable run is left as it was and a later sitting resumes it and branches again.
Everything is seeded (numpy, torch, crop/augmentation stream).

State: ``--state DIR`` holds ``last.pt`` (weights, EMA, optimiser moments in bfloat16, step,
random-generator states, cumulative training seconds; a few MB, written atomically every
``--save-minutes`` and at the end) and ``log.jsonl``, append-only: one record every 50 steps
(loss terms) and one every ``--eval-minutes`` with the held-out figures of the EMA model
(``evaluate.py``'s full-frame mode on ``--eval-data``). A run whose state folder has a ``last.pt``
continues it (the arguments that define the model and the data come from the checkpoint; see
``--fresh``). On resume the epoch's batch order restarts, so a resumed run is seeded but not
step-for-step identical to an uninterrupted one.

Runs on CUDA when torch sees a GPU (``--device auto``), on ``--threads`` CPU threads otherwise.

Example (the repository's committed state; ``resume.sh`` renders the data and runs this):
  python train.py --input rgbd --state state/rgbd --data WORK/sharpy-train WORK/sharpy-train2 \\
      --eval-data WORK/sharpy-eval --minutes 120
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import random
import signal
import time

import numpy as np
import torch
import torch.nn.functional as F

from dataset import DenseDataset, batches, load_export
from evaluate import evaluate, label_bins
from model import DenseNet, count_parameters

# Arguments that define the model, the data and the loss: a resumed run takes them from its
# checkpoint, so a sitting cannot silently change what is being trained.
PINNED = ("input", "width", "height", "batch", "lr", "weight_decay", "warmup", "dice_weight",
          "flip_p", "f_weight", "beta", "ema", "seed")



def folder_name(path):
    """A data folder as the log records it: its name, which data.sh renders under WORK (a log
    names no machine's paths)."""
    return os.path.basename(os.path.normpath(path))

def loss_fn(logits, corr, mask, corr_gt, f_weight: float, beta: float, dice_weight: float = 0.0):
    """Returns (total, ce, f, dice) losses; F loss is smooth L1 inside the ground-truth hand mask."""
    ce = F.cross_entropy(logits, mask)
    hand = (mask > 0).unsqueeze(1).float()
    n = hand.sum() * 3
    f = (F.smooth_l1_loss(corr, corr_gt, reduction="none", beta=beta) * hand).sum() / n.clamp(min=1)
    prob = torch.softmax(logits, 1)[:, 1:]
    gt = torch.stack([mask == 1, mask == 2], 1).float()
    inter = (prob * gt).sum(dim=(0, 2, 3))
    dice = 1 - ((2 * inter + 1) / (prob.sum(dim=(0, 2, 3)) + gt.sum(dim=(0, 2, 3)) + 1)).mean()
    return ce + f_weight * f + dice_weight * dice, ce, f, dice


def build_model(a: dict) -> DenseNet:
    """The model a checkpoint's arguments describe."""
    return DenseNet(a["width"], a["height"], rgbd=a["input"] == "rgbd")


class Ema:
    """Exponential moving average of a model's parameters and buffers (BatchNorm statistics)."""

    def __init__(self, model: torch.nn.Module, decay: float):
        self.decay = decay
        self.state = {k: v.detach().clone() for k, v in model.state_dict().items()}

    @torch.no_grad()
    def update(self, model: torch.nn.Module) -> None:
        """state ← decay · state + (1 − decay) · model (integer buffers are copied)."""
        for k, v in model.state_dict().items():
            if v.dtype.is_floating_point:
                self.state[k].mul_(self.decay).add_(v.detach(), alpha=1 - self.decay)
            else:
                self.state[k].copy_(v)


def parse_args():
    """Command-line arguments."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--data", required=True, nargs="+", help="sharpy synth export folder(s)")
    p.add_argument("--eval-data", help="held-out export (a seed never used in training) for the log")
    p.add_argument("--state", required=True, help="state folder: last.pt and log.jsonl")
    p.add_argument("--fresh", action="store_true", help="start over even if the state has a last.pt")
    p.add_argument("--cooldown-from", metavar="STABLE",
                   help="branch a cooldown off STABLE/last.pt into --state (left untouched: STABLE)")
    p.add_argument("--cooldown-steps", type=int, default=2000,
                   help="steps of the cooldown's linear decay of the rate to zero")
    p.add_argument("--input", choices=("rgb", "rgbd"), default="rgb", help="model contract")
    p.add_argument("--width", type=int, default=160)
    p.add_argument("--height", type=int, default=120)
    p.add_argument("--batch", type=int, default=16)
    p.add_argument("--lr", type=float, default=2e-3)
    p.add_argument("--weight-decay", type=float, default=1e-4)
    p.add_argument("--warmup", type=int, default=300, help="linear warm-up steps")
    p.add_argument("--ema", type=float, default=0.999, help="decay of the weights' moving average")
    p.add_argument("--dice-weight", type=float, default=0.5)
    p.add_argument("--flip-p", type=float, default=0.5, help="horizontal flip (left/right swap)")
    p.add_argument("--f-weight", type=float, default=10.0)
    p.add_argument("--beta", type=float, default=0.05, help="smooth L1 transition point")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--minutes", type=float, default=20.0, help="wall-clock budget of this sitting")
    p.add_argument("--max-steps", type=int, default=None, help="stop at this total step count")
    p.add_argument("--threads", type=int, default=2, help="CPU threads (ignored on a GPU)")
    p.add_argument("--device", default="auto", help="auto (CUDA when present), cpu or cuda")
    p.add_argument("--save-minutes", type=float, default=3.0)
    p.add_argument("--eval-minutes", type=float, default=10.0)
    p.add_argument("--max-frames", type=int, default=None)
    return p.parse_args()


def main():
    """Parses arguments, resumes or starts, and trains for one sitting."""
    args = parse_args()
    os.makedirs(args.state, exist_ok=True)
    ck_path = os.path.join(args.state, "last.pt")
    ck = None
    source = os.path.join(args.cooldown_from, "last.pt") if args.cooldown_from else ck_path
    if args.cooldown_from and not os.path.exists(source):
        raise SystemExit(f"--cooldown-from {args.cooldown_from}: no last.pt there to branch from")
    if os.path.exists(source) and not args.fresh:
        ck = torch.load(source, map_location="cpu", weights_only=False)
        for k in PINNED:
            setattr(args, k, ck["args"][k])
    a = vars(args)
    device = torch.device("cuda" if args.device == "auto" and torch.cuda.is_available()
                          else ("cpu" if args.device == "auto" else args.device))
    torch.set_num_threads(args.threads)
    random.seed(args.seed)
    np.random.seed(args.seed)
    torch.manual_seed(args.seed)

    t0 = time.time()
    frames = [fr for d in args.data for fr in load_export(d, args.max_frames)]
    eval_frames = load_export(args.eval_data) if args.eval_data else []
    bins = label_bins(args.eval_data) if args.eval_data else None
    print(f"loaded {len(frames)} training and {len(eval_frames)} held-out frames in "
          f"{time.time() - t0:.1f} s", flush=True)
    ds = DenseDataset(frames, args.width, args.height, augment=True, seed=args.seed, flip_p=args.flip_p)
    model = build_model(a).to(device).to(memory_format=torch.channels_last)
    opt = torch.optim.AdamW(model.parameters(), lr=args.lr, weight_decay=args.weight_decay)
    rng = np.random.default_rng(args.seed + 1)
    step, seconds = 0, 0.0
    if ck is not None:
        model.load_state_dict(ck["model"])
        opt.load_state_dict(ck["opt"])  # bfloat16 moments are cast back to the parameters' dtype
        step, seconds = int(ck["step"]), float(ck["train_seconds"])
        rng.bit_generator.state = ck["rng"]
        ds.rng.bit_generator.state = ck["ds_rng"]
        torch.set_rng_state(ck["torch_rng"])
    ema = Ema(model, args.ema)
    if ck is not None:
        ema.state = {k: v.to(device) for k, v in ck["ema"].items()}
    log = open(os.path.join(args.state, "log.jsonl"), "a")

    def write(rec):
        log.write(json.dumps(rec) + "\n")
        log.flush()
        print(rec, flush=True)

    cooldown_start = step if args.cooldown_from else None
    write({"event": "cooldown" if args.cooldown_from else ("resume" if ck else "start"),
           "step": step, "train_seconds": round(seconds),
           **({"from": args.cooldown_from, "cooldown_steps": args.cooldown_steps}
              if args.cooldown_from else {}),
           "input": args.input, "parameters": count_parameters(model), "frames": len(frames),
           "data": [folder_name(d) for d in args.data], "device": str(device), "threads": args.threads,
           "machine": f"{platform.machine()} {os.cpu_count()} cpus", "torch": torch.__version__,
           "date": time.strftime("%Y-%m-%d %H:%M")})

    def save():
        opt_state = opt.state_dict()  # holds the live tensors: convert copies, not in place
        low = ("exp_avg", "exp_avg_sq")
        opt_state = {"param_groups": opt_state["param_groups"],
                     "state": {i: {k: v.to("cpu", torch.bfloat16) if k in low else v.cpu()
                                   for k, v in st.items()}
                               for i, st in opt_state["state"].items()}}
        state = {"model": {k: v.cpu() for k, v in model.state_dict().items()},
                 "ema": {k: v.cpu() for k, v in ema.state.items()}, "opt": opt_state,
                 "step": step, "train_seconds": round(seconds, 1), "args": a,
                 "rng": rng.bit_generator.state, "ds_rng": ds.rng.bit_generator.state,
                 "torch_rng": torch.get_rng_state()}
        torch.save(state, ck_path + ".tmp")
        os.replace(ck_path + ".tmp", ck_path)  # a reader never sees a half-written checkpoint

    evaluated = [-1]

    def held_out(weights: str = "ema"):
        if not eval_frames or evaluated[0] == (step, weights):
            return
        evaluated[0] = (step, weights)
        net = build_model(a)
        state = ema.state if weights == "ema" else model.state_dict()
        net.load_state_dict({k: v.detach().cpu() for k, v in state.items()})
        net.eval()

        def predict(x, d):
            with torch.no_grad():
                lg, pc = net(torch.from_numpy(x), None if d is None else torch.from_numpy(d))
            return lg.numpy(), pc.numpy()

        r = evaluate(predict, eval_frames, "full", 0.0, args.width, args.height,
                     args.input == "rgbd", bins)
        write({"event": "eval", "step": step, "train_seconds": round(seconds), "weights": weights,
               "data": folder_name(args.eval_data), **{k: v for k, v in r.items() if k != "mode"}})

    # Ctrl-C or a kill ends the sitting as the budget does: the state is saved, nothing is lost.
    interrupted = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda num, _frame: interrupted.append(num))

    start = last_save = last_eval = time.time()
    budget = args.minutes * 60
    tick = time.time()
    done = False
    while not done:
        model.train()
        for img, depth, mask, corr in batches(ds, args.batch, rng):
            cooled = cooldown_start is not None and step >= cooldown_start + args.cooldown_steps
            if (interrupted or time.time() - start >= budget or cooled
                    or (args.max_steps and step >= args.max_steps)):
                done = True
                break
            lr = args.lr * min(1.0, (step + 1) / args.warmup)
            if cooldown_start is not None:  # linear decay to zero over the cooldown
                lr *= 1 - (step - cooldown_start) / args.cooldown_steps
            for g in opt.param_groups:
                g["lr"] = lr
            x = torch.from_numpy(img).to(device).contiguous(memory_format=torch.channels_last)
            d = torch.from_numpy(depth).to(device) if args.input == "rgbd" else None
            if d is not None:
                d = d.contiguous(memory_format=torch.channels_last)
            logits, pred = model(x, d)
            total, ce, f, dice = loss_fn(logits, pred, torch.from_numpy(mask).to(device),
                                         torch.from_numpy(corr).to(device), args.f_weight,
                                         args.beta, args.dice_weight)
            opt.zero_grad()
            total.backward()
            opt.step()
            ema.update(model)
            step += 1
            now = time.time()
            seconds += now - tick
            tick = now
            if step % 50 == 0:
                write({"step": step, "train_seconds": round(seconds), "lr": lr,
                       "loss": round(total.item(), 5), "ce": round(ce.item(), 5),
                       "f": round(f.item(), 5), "dice": round(dice.item(), 5)})
            if now - last_save >= args.save_minutes * 60:
                save()
                last_save = now
            if now - last_eval >= args.eval_minutes * 60:
                held_out()
                last_eval = tick = time.time()
    save()
    if not interrupted:
        held_out()
        if cooldown_start is not None:  # at the end of a decay the raw weights may beat their average
            held_out("model")
    write({"event": "stop", "step": step, "train_seconds": round(seconds),
           **({"signal": interrupted[0]} if interrupted else {})})


if __name__ == "__main__":
    main()
