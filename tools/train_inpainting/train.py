#!/usr/bin/python3
"""Trains the panorama inpainting GAN (docs/design.md section 9.4) on ../shared/data/panoramas/train.

  /usr/bin/python3 tools/train_inpainting/train.py --data ../shared/data/panoramas/train \
      --work /tmp/geomr-inpaint-train

The defaults are the recipe of the shipped model (data/models/inpainting.md): L1 pixel loss,
adversarial weight 0.003 from iteration 300, all training panoramas, 400 iterations.
Deterministic for a given --seed (single process, fixed RNG streams, deterministic torch ops).
Resumable: checkpoints go to WORK/checkpoint.pt every --save-every iterations (and at the end)
and a rerun with the same WORK continues from the last one. Losses go to WORK/loss_log.csv.
Checkpoints never go into git: WORK defaults to /tmp. With --val-panoramas K, K training
panoramas are held out: every --val-every iterations the hole PSNR on a fixed set of their samples
goes to WORK/val_log.csv and the best generator so far to WORK/best.pt (the model card reports
why the shipped model does not come from such a run).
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
    p.add_argument("--iters", type=int, default=400)
    p.add_argument("--batch", type=int, default=16)
    p.add_argument("--lr", type=float, default=2e-4)
    p.add_argument("--pixel-loss", choices=["l1", "l2"], default="l1",
                   help="pixel loss over the holes: l2 (as Pathak et al.; what PSNR measures) or l1")
    p.add_argument("--adv-weight", type=float, default=0.003,
                   help="weight of the adversarial loss; the pixel loss has weight 1")
    p.add_argument("--known-weight", type=float, default=0.2,
                   help="weight of the pixel loss on known pixels relative to the holes")
    p.add_argument("--adv-start", type=int, default=300, help="iterations of pixel loss only first")
    p.add_argument("--seed", type=int, default=7)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--save-every", type=int, default=100)
    p.add_argument("--mask-bank", type=int, default=1200, help="masks generated up front")
    p.add_argument("--val-panoramas", type=int, default=0,
                   help="training panoramas held out for validation (every k-th file sorted)")
    p.add_argument("--val-samples", type=int, default=128, help="fixed validation samples")
    p.add_argument("--val-every", type=int, default=100,
                   help="validate every N iterations; the best generator goes to WORK/best.pt")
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
            tone = pd.to_tone(rgb, scale)
            t = tone * 2 - 1  # [-1, 1]
            # Holes pre-filled by pull-push in the tone domain, as Inpainter::complete does.
            filled = pd.pull_push(tone, m) * 2 - 1
            x = np.concatenate([filled, m[..., None]], -1)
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
    all_files = pd.list_panoramas(a.data)
    step = max(1, len(all_files) // max(a.val_panoramas, 1))
    val_files = all_files[step // 2::step][:a.val_panoramas] if a.val_panoramas else []
    files = [f for f in all_files if f not in val_files]
    print(f"{len(files)} training panoramas, {len(val_files)} held out for validation: " +
          ", ".join(os.path.basename(f) for f in val_files), flush=True)
    sampler = Sampler(files, rng, a.mask_bank)
    # A fixed validation set from its own RNG stream, so that it is the same on every resume.
    val = Sampler(val_files, np.random.default_rng(a.seed + 1), 64).batch(a.val_samples) \
        if val_files else None

    gen, disc = model.Generator(), model.Discriminator()
    opt_g = torch.optim.Adam(gen.parameters(), lr=a.lr, betas=(0.5, 0.999))
    opt_d = torch.optim.Adam(disc.parameters(), lr=a.lr, betas=(0.5, 0.999))
    ckpt_path = os.path.join(a.work, "checkpoint.pt")
    log_path = os.path.join(a.work, "loss_log.csv")
    start = 0
    best = {"psnr_db": -1.0, "iter": 0}  # of the validation, see validate()
    if os.path.exists(ckpt_path):
        ck = torch.load(ckpt_path)
        gen.load_state_dict(ck["gen"])
        disc.load_state_dict(ck["disc"])
        opt_g.load_state_dict(ck["opt_g"])
        opt_d.load_state_dict(ck["opt_d"])
        rng.bit_generator.state = ck["numpy_rng"]
        torch.set_rng_state(ck["torch_rng"])
        start = ck["iter"]
        best.update(ck.get("best", {}))
        print(f"resumed from {ckpt_path} at iteration {start}", flush=True)
    new_log = not os.path.exists(log_path) or start == 0
    log = open(log_path, "w" if new_log else "a", newline="")
    writer = csv.writer(log)
    if new_log:
        writer.writerow(["iter", "l1_hole", "l1_known", "adv_g", "loss_d", "seconds"])

    best_path = os.path.join(a.work, "best.pt")
    val_path = os.path.join(a.work, "val_log.csv")

    def val_psnr(fill):
        """PSNR over the holes of the fixed validation samples, tone t = (n + 1) / 2 in [0, 1]."""
        sq, count = 0.0, 0.0
        with torch.no_grad():
            for i in range(0, a.val_samples, 16):
                x, target, m = (v[i:i + 16] for v in val)
                out = fill(x).clamp(-1, 1)
                hole = 1 - m
                sq += float((((out - target) / 2) ** 2 * hole).sum())
                count += 3 * float(hole.sum())
        return 10 * math.log10(1.0 / max(sq / max(count, 1), 1e-12))

    if val is not None:
        print(f"validation, pull-push alone (the network input): hole PSNR "
              f"{val_psnr(lambda x: x[:, :3]):.2f} dB", flush=True)

    def validate(it):
        gen.eval()
        psnr = val_psnr(gen)
        new = not os.path.exists(val_path)
        with open(val_path, "a", newline="") as fh:
            w = csv.writer(fh)
            if new:
                w.writerow(["iter", "val_hole_psnr_db"])
            w.writerow([it, f"{psnr:.3f}"])
        if psnr > best["psnr_db"]:
            best.update(psnr_db=psnr, iter=it)
            tmp = best_path + ".tmp"
            torch.save({"gen": gen.state_dict(), "iter": it, "val_hole_psnr_db": psnr,
                        "args": vars(a), "train_files": [os.path.basename(f) for f in files],
                        "val_files": [os.path.basename(f) for f in val_files]}, tmp)
            os.replace(tmp, best_path)
        print(f"validation at {it}: hole PSNR {psnr:.2f} dB (best {best['psnr_db']:.2f} dB at "
              f"{best['iter']})", flush=True)

    def save(it):
        tmp = ckpt_path + ".tmp"
        torch.save({"gen": gen.state_dict(), "disc": disc.state_dict(), "opt_g": opt_g.state_dict(),
                    "opt_d": opt_d.state_dict(), "numpy_rng": rng.bit_generator.state,
                    "torch_rng": torch.get_rng_state(), "iter": it, "args": vars(a),
                    "train_files": [os.path.basename(f) for f in files], "best": dict(best)}, tmp)
        os.replace(tmp, ckpt_path)

    t0 = time.time()
    for it in range(start, a.iters):
        x, target, m = sampler.batch(a.batch)
        gen.train()
        disc.train()
        out = gen(x)
        comp = m * target + (1 - m) * out  # what the C++ side shows: known pixels kept
        hole = 1 - m
        err = (out - target).abs()
        l1_hole = (err * hole).sum() / (3 * hole.sum() + 1)
        l1_known = (err * m).sum() / (3 * m.sum() + 1)
        if a.pixel_loss == "l2":
            pix_hole = (err ** 2 * hole).sum() / (3 * hole.sum() + 1)
            pix_known = (err ** 2 * m).sum() / (3 * m.sum() + 1)
        else:
            pix_hole, pix_known = l1_hole, l1_known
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
        loss_g = pix_hole + a.known_weight * pix_known + (a.adv_weight * adv_g if use_adv else 0)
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
        if val is not None and ((it + 1) % a.val_every == 0 or it + 1 == a.iters):
            validate(it + 1)
        if (it + 1) % a.save_every == 0 or it + 1 == a.iters:
            save(it + 1)
    log.close()
    print("done", flush=True)


if __name__ == "__main__":
    main()
