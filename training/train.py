"""Trains the dense detector on a `sharpy synth export` folder.

Loss (per batch):
  * cross-entropy over the 3-class mask (background / left / right) at every pixel, and
  * the paper's smooth L1 on the correspondence image F, only inside the ground-truth hand mask
    (mean over hand pixels and channels), weighted by ``--f-weight``.

Adam with a cosine learning-rate decay over a wall-clock budget (``--minutes``) or a number of
epochs, whichever ends first. Everything is seeded (numpy, torch, crop/augmentation stream);
``torch.set_num_threads`` is fixed so runs on the same machine repeat. A checkpoint
(``last.pt``: model, optimiser, step, args) is written every ``--save-every`` steps and at the end.

Example:
  python train.py --data /tmp/sharpy-train --out /tmp/sharpy-run --minutes 20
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


def loss_fn(logits, corr, mask, corr_gt, f_weight: float, beta: float):
    """Returns (total, ce, f) losses; F loss is smooth L1 inside the ground-truth hand mask."""
    ce = F.cross_entropy(logits, mask)
    hand = (mask > 0).unsqueeze(1).float()
    n = hand.sum() * 3
    f = (F.smooth_l1_loss(corr, corr_gt, reduction="none", beta=beta) * hand).sum() / n.clamp(min=1)
    return ce + f_weight * f, ce, f


def main():
    """Parses arguments and trains."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--data", required=True, help="sharpy synth export folder")
    p.add_argument("--out", required=True, help="output folder for checkpoints and log")
    p.add_argument("--width", type=int, default=160)
    p.add_argument("--height", type=int, default=120)
    p.add_argument("--batch", type=int, default=16)
    p.add_argument("--lr", type=float, default=3e-3)
    p.add_argument("--epochs", type=int, default=1000)
    p.add_argument("--minutes", type=float, default=20.0, help="wall-clock training budget")
    p.add_argument("--f-weight", type=float, default=10.0)
    p.add_argument("--beta", type=float, default=0.05, help="smooth L1 transition point")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--save-every", type=int, default=200)
    p.add_argument("--max-frames", type=int, default=None)
    args = p.parse_args()

    random.seed(args.seed)
    np.random.seed(args.seed)
    torch.manual_seed(args.seed)
    torch.set_num_threads(args.threads)
    os.makedirs(args.out, exist_ok=True)

    t0 = time.time()
    frames = load_export(args.data, args.max_frames)
    print(f"loaded {len(frames)} frames in {time.time() - t0:.1f} s", flush=True)
    ds = DenseDataset(frames, args.width, args.height, augment=True, seed=args.seed)
    model = DenseNet(args.width, args.height)
    print(f"model: {count_parameters(model)} parameters, input {args.width}x{args.height}", flush=True)
    opt = torch.optim.Adam(model.parameters(), lr=args.lr)
    rng = np.random.default_rng(args.seed + 1)
    budget = args.minutes * 60
    log = open(os.path.join(args.out, "train_log.jsonl"), "w")

    def save(step):
        torch.save({"model": model.state_dict(), "opt": opt.state_dict(), "step": step,
                    "args": vars(args)}, os.path.join(args.out, "last.pt"))

    start, step, done = time.time(), 0, False
    for epoch in range(args.epochs):
        model.train()
        for img, mask, corr in batches(ds, args.batch, rng):
            frac = (time.time() - start) / budget
            if frac >= 1:
                done = True
                break
            lr = args.lr * (0.02 + 0.98 * 0.5 * (1 + math.cos(math.pi * frac)))
            for g in opt.param_groups:
                g["lr"] = lr
            logits, pred = model(torch.from_numpy(img))
            total, ce, f = loss_fn(logits, pred, torch.from_numpy(mask), torch.from_numpy(corr),
                                   args.f_weight, args.beta)
            opt.zero_grad()
            total.backward()
            opt.step()
            step += 1
            if step % 20 == 0:
                rec = {"step": step, "epoch": epoch, "t": round(time.time() - start, 1),
                       "lr": lr, "loss": total.item(), "ce": ce.item(), "f": f.item()}
                log.write(json.dumps(rec) + "\n")
                log.flush()
                print(rec, flush=True)
            if step % args.save_every == 0:
                save(step)
        if done:
            break
    save(step)
    print(f"trained {step} steps ({step * args.batch} samples) in {time.time() - start:.0f} s",
          flush=True)


if __name__ == "__main__":
    main()
