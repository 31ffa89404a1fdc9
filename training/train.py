"""Trains the dense detector on a `sharpy synth export` folder.

Loss (per batch):
  * cross-entropy over the 3-class mask (background / left / right) at every pixel (mask and side),
  * a soft Dice loss on the left and right classes (``--dice-weight``): hands cover a few percent
    of the pixels, and Dice is the differentiable stand-in for the per-hand IoU target, and
  * the paper's smooth L1 on the correspondence image F, only inside the ground-truth hand mask
    (mean over hand pixels and channels), weighted by ``--f-weight``.

AdamW with a short warm-up and a cosine learning-rate decay over a wall-clock budget
(``--minutes``) or a number of epochs, whichever ends first. Everything is seeded (numpy, torch,
crop/augmentation stream); ``torch.set_num_threads`` is fixed so runs on the same machine repeat.
A checkpoint (``last.pt``: model, optimiser, step, args) is written every ``--save-minutes`` and at
the end; every ``--keep-minutes`` a copy ``step_<N>.pt`` is kept for the learning curve.

Example:
  python train.py --data /tmp/sharpy-train /tmp/sharpy-train2 --out /tmp/sharpy-run --minutes 90
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import time

import numpy as np
import torch
import torch.nn.functional as F

from dataset import DenseDataset, batches, load_export
from model import DenseNet, count_parameters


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


def main():
    """Parses arguments and trains."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--data", required=True, nargs="+", help="sharpy synth export folder(s)")
    p.add_argument("--out", required=True, help="output folder for checkpoints and log")
    p.add_argument("--width", type=int, default=160)
    p.add_argument("--height", type=int, default=120)
    p.add_argument("--batch", type=int, default=16)
    p.add_argument("--lr", type=float, default=2e-3)
    p.add_argument("--weight-decay", type=float, default=1e-4)
    p.add_argument("--warmup", type=int, default=300, help="linear warm-up steps")
    p.add_argument("--dice-weight", type=float, default=0.5)
    p.add_argument("--flip-p", type=float, default=0.5, help="horizontal flip (left/right swap)")
    p.add_argument("--epochs", type=int, default=1000)
    p.add_argument("--minutes", type=float, default=20.0, help="wall-clock training budget")
    p.add_argument("--f-weight", type=float, default=10.0)
    p.add_argument("--beta", type=float, default=0.05, help="smooth L1 transition point")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--save-minutes", type=float, default=3.0)
    p.add_argument("--keep-minutes", type=float, default=15.0)
    p.add_argument("--max-frames", type=int, default=None)
    p.add_argument("--init", default=None,
                   help="continue from this checkpoint (weights, optimiser state and step count; "
                        "the learning-rate schedule restarts over the new --minutes)")
    args = p.parse_args()

    random.seed(args.seed)
    np.random.seed(args.seed)
    torch.manual_seed(args.seed)
    torch.set_num_threads(args.threads)
    os.makedirs(args.out, exist_ok=True)

    t0 = time.time()
    frames = [fr for d in args.data for fr in load_export(d, args.max_frames)]
    print(f"loaded {len(frames)} frames in {time.time() - t0:.1f} s", flush=True)
    ds = DenseDataset(frames, args.width, args.height, augment=True, seed=args.seed, flip_p=args.flip_p)
    model = DenseNet(args.width, args.height).to(memory_format=torch.channels_last)
    print(f"model: {count_parameters(model)} parameters, input {args.width}x{args.height}", flush=True)
    opt = torch.optim.AdamW(model.parameters(), lr=args.lr, weight_decay=args.weight_decay)
    rng = np.random.default_rng(args.seed + 1)
    budget = args.minutes * 60
    log = open(os.path.join(args.out, "train_log.jsonl"), "w")

    def save(step, name="last.pt"):
        path = os.path.join(args.out, name)
        torch.save({"model": model.state_dict(), "opt": opt.state_dict(), "step": step,
                    "t": round(time.time() - start, 1), "args": vars(args)}, path + ".tmp")
        os.replace(path + ".tmp", path)  # a reader never sees a half-written checkpoint

    step = 0
    if args.init:
        ck = torch.load(args.init, map_location="cpu")
        model.load_state_dict(ck["model"])
        opt.load_state_dict(ck["opt"])
        step = int(ck.get("step", 0))
        print(f"continuing from {args.init} at step {step}", flush=True)
    first_step = step
    start, done = time.time(), False
    last_save = last_keep = start
    for epoch in range(args.epochs):
        model.train()
        for img, mask, corr in batches(ds, args.batch, rng):
            frac = (time.time() - start) / budget
            if frac >= 1:
                done = True
                break
            lr = args.lr * (0.02 + 0.98 * 0.5 * (1 + math.cos(math.pi * frac)))
            lr *= min(1.0, (step - first_step + 1) / args.warmup)
            for g in opt.param_groups:
                g["lr"] = lr
            x = torch.from_numpy(img).contiguous(memory_format=torch.channels_last)
            logits, pred = model(x)
            total, ce, f, dice = loss_fn(logits, pred, torch.from_numpy(mask), torch.from_numpy(corr),
                                         args.f_weight, args.beta, args.dice_weight)
            opt.zero_grad()
            total.backward()
            opt.step()
            step += 1
            if step % 50 == 0:
                rec = {"step": step, "epoch": epoch, "t": round(time.time() - start, 1),
                       "lr": lr, "loss": total.item(), "ce": ce.item(), "f": f.item(),
                       "dice": dice.item()}
                log.write(json.dumps(rec) + "\n")
                log.flush()
                print(rec, flush=True)
            now = time.time()
            if now - last_save >= args.save_minutes * 60:
                save(step)
                last_save = now
            if now - last_keep >= args.keep_minutes * 60:
                save(step, f"step_{step}.pt")
                last_keep = now
        if done:
            break
    save(step)
    print(f"trained {step} steps ({step * args.batch} samples) in {time.time() - start:.0f} s",
          flush=True)


if __name__ == "__main__":
    main()
