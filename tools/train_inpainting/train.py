#!/usr/bin/python3
"""Trains the panorama inpainting GAN (SPEC 9.4) on ../shared/data/panoramas/train.

  /usr/bin/python3 tools/train_inpainting/train.py --data ../shared/data/panoramas/train \
      --work /tmp/geomr-inpaint-train --iters 4000

Deterministic for a given --seed (single process, fixed RNG streams, deterministic torch ops).
Resumable: checkpoints go to WORK/checkpoint.pt every --save-every iterations (and at the end)
and a rerun with the same WORK continues from the last one. Losses go to WORK/loss_log.csv.
Checkpoints never go into git: WORK defaults to /tmp.
"""

import argparse
import csv
import math
import os
import time

import cv2
import numpy as np
import torch
import torch.nn.functional as F

import model
import panorama_data as pd


def parse_args():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--data", default=os.path.join(os.path.dirname(__file__),
                                                  "../../../shared/data/panoramas/train"))
    p.add_argument("--work", default="/tmp/geomr-inpaint-train")
    p.add_argument("--iters", type=int, default=4000)
    p.add_argument("--batch", type=int, default=16)
    p.add_argument("--lr", type=float, default=2e-4)
    p.add_argument("--adv-weight", type=float, default=0.003,
                   help="weight of the adversarial loss; the L1 pixel loss has weight 1")
    p.add_argument("--known-weight", type=float, default=0.2,
                   help="weight of the L1 loss on known pixels relative to the holes")
    p.add_argument("--adv-start", type=int, default=300, help="iterations of pixel loss only first")
    p.add_argument("--seed", type=int, default=7)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--save-every", type=int, default=100)
    p.add_argument("--mask-bank", type=int, default=1200, help="masks generated up front")
    return p.parse_args()


class Sampler:
    """Augmented (panorama, mask) batches from the training panoramas, all from one RNG."""

    def __init__(self, files, rng, bank_size):
        self.rng = rng
        self.images = []
        for f in files:
            img = pd.load_hdr_rgb(f)
            # 2x the network size keeps detail for the rotated resampling below.
            self.images.append(cv2.resize(img, (2 * pd.NET_W, 2 * pd.NET_H),
                                          interpolation=cv2.INTER_AREA))
        self.masks = [pd.random_mask(rng) for _ in range(bank_size)]

    def panorama(self):
        img = self.images[int(self.rng.integers(len(self.images)))]
        yaw = self.rng.uniform(-math.pi, math.pi)  # a yaw rotation is a roll of columns
        pitch = math.radians(float(np.clip(self.rng.normal(0, 3), -8, 8)))
        roll = math.radians(float(np.clip(self.rng.normal(0, 3), -8, 8)))
        out = pd.rotate_panorama(img, pd.rotation(yaw, pitch, roll), pd.NET_W, pd.NET_H)
        if self.rng.uniform() < 0.5:
            out = out[:, ::-1]
        exposure = 2.0 ** self.rng.uniform(-2, 2)
        white = np.exp(self.rng.normal(0, 0.12, 3)).astype(np.float32)
        return np.maximum(out * (exposure * white), 0).astype(np.float32)

    def mask(self):
        m = self.masks[int(self.rng.integers(len(self.masks)))]
        m = np.roll(m, int(self.rng.integers(pd.NET_W)), axis=1)
        if self.rng.uniform() < 0.5:
            m = m[:, ::-1]
        return np.ascontiguousarray(m)

    def batch(self, n):
        inputs, targets, masks = [], [], []
        for _ in range(n):
            rgb = self.panorama()
            m = self.mask()
            scale = pd.exposure_scale(rgb, m > 0.5)
            t = pd.to_tone(rgb, scale) * 2 - 1  # [-1, 1]
            x = np.concatenate([t * m[..., None], m[..., None]], -1)
            inputs.append(x.transpose(2, 0, 1))
            targets.append(t.transpose(2, 0, 1))
            masks.append(m[None])
        return (torch.from_numpy(np.stack(inputs)).float(), torch.from_numpy(np.stack(targets)).float(),
                torch.from_numpy(np.stack(masks)).float())


def main():
    a = parse_args()
    os.makedirs(a.work, exist_ok=True)
    torch.set_num_threads(a.threads)
    torch.manual_seed(a.seed)
    torch.use_deterministic_algorithms(True)
    rng = np.random.default_rng(a.seed)
    files = pd.list_panoramas(a.data)
    sampler = Sampler(files, rng, a.mask_bank)

    gen, disc = model.Generator(), model.Discriminator()
    opt_g = torch.optim.Adam(gen.parameters(), lr=a.lr, betas=(0.5, 0.999))
    opt_d = torch.optim.Adam(disc.parameters(), lr=a.lr, betas=(0.5, 0.999))
    ckpt_path = os.path.join(a.work, "checkpoint.pt")
    log_path = os.path.join(a.work, "loss_log.csv")
    start = 0
    if os.path.exists(ckpt_path):
        ck = torch.load(ckpt_path)
        gen.load_state_dict(ck["gen"])
        disc.load_state_dict(ck["disc"])
        opt_g.load_state_dict(ck["opt_g"])
        opt_d.load_state_dict(ck["opt_d"])
        rng.bit_generator.state = ck["numpy_rng"]
        torch.set_rng_state(ck["torch_rng"])
        start = ck["iter"]
        print(f"resumed from {ckpt_path} at iteration {start}", flush=True)
    new_log = not os.path.exists(log_path) or start == 0
    log = open(log_path, "w" if new_log else "a", newline="")
    writer = csv.writer(log)
    if new_log:
        writer.writerow(["iter", "l1_hole", "l1_known", "adv_g", "loss_d", "seconds"])

    def save(it):
        tmp = ckpt_path + ".tmp"
        torch.save({"gen": gen.state_dict(), "disc": disc.state_dict(), "opt_g": opt_g.state_dict(),
                    "opt_d": opt_d.state_dict(), "numpy_rng": rng.bit_generator.state,
                    "torch_rng": torch.get_rng_state(), "iter": it, "args": vars(a),
                    "train_files": [os.path.basename(f) for f in files]}, tmp)
        os.replace(tmp, ckpt_path)

    t0 = time.time()
    for it in range(start, a.iters):
        x, target, m = sampler.batch(a.batch)
        gen.train()
        disc.train()
        out = gen(x)
        comp = m * target + (1 - m) * out  # what the C++ side shows: known pixels kept
        hole = 1 - m
        l1_hole = ((out - target).abs() * hole).sum() / (3 * hole.sum() + 1)
        l1_known = ((out - target).abs() * m).sum() / (3 * m.sum() + 1)
        use_adv = it >= a.adv_start
        loss_d = torch.zeros(())
        adv_g = torch.zeros(())
        if use_adv:
            real = disc(torch.cat([target, m], 1))
            fake = disc(torch.cat([comp.detach(), m], 1))
            loss_d = 0.5 * (F.binary_cross_entropy_with_logits(real, torch.ones_like(real)) +
                            F.binary_cross_entropy_with_logits(fake, torch.zeros_like(fake)))
            opt_d.zero_grad()
            loss_d.backward()
            opt_d.step()
            fake_g = disc(torch.cat([comp, m], 1))
            adv_g = F.binary_cross_entropy_with_logits(fake_g, torch.ones_like(fake_g))
        loss_g = l1_hole + a.known_weight * l1_known + (a.adv_weight * adv_g if use_adv else 0)
        opt_g.zero_grad()
        loss_g.backward()
        opt_g.step()
        writer.writerow([it + 1, f"{l1_hole.item():.5f}", f"{l1_known.item():.5f}",
                         f"{adv_g.item():.4f}", f"{loss_d.item():.4f}", f"{time.time() - t0:.1f}"])
        if (it + 1) % 20 == 0:
            log.flush()
            print(f"iter {it + 1}/{a.iters} l1_hole {l1_hole.item():.4f} l1_known "
                  f"{l1_known.item():.4f} adv_g {adv_g.item():.3f} loss_d {loss_d.item():.3f} "
                  f"{time.time() - t0:.0f}s", flush=True)
        if (it + 1) % a.save_every == 0 or it + 1 == a.iters:
            save(it + 1)
    log.close()
    print("done", flush=True)


if __name__ == "__main__":
    main()
