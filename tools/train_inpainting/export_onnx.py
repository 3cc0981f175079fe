#!/usr/bin/python3
"""Exports the trained generator to ONNX for OpenCV's DNN module, and writes the fixed
input / expected output pair the C++ tests compare against.

  /usr/bin/python3 tools/train_inpainting/export_onnx.py --checkpoint /tmp/geomr-inpaint-train/checkpoint.pt

Writes (paths relative to the repository root):
  data/models/inpainting.onnx                    opset 11 (OpenCV 4.6 reads it), 1x4x128x256 -> 1x3x128x256
  tests/data/environment/onnx_input_tone.png     8-bit RGB tone values t, holes pre-filled by pull-push
                                                 (input R, G, B = 2 t - 1)
  tests/data/environment/onnx_input_mask.png     8-bit mask, 255 = known (input channel 4 = mask / 255)
  tests/data/environment/identity_inpainting.onnx a network that returns its RGB input (no correction)
  tests/data/environment/onnx_expected.png       16-bit RGB, (clamp(output, -1, 1) + 1) / 2 * 65535 from PyTorch
The test panorama is a CC0 Poly Haven panorama from the training set (see tests/data/environment/README.md).
It also checks that cv2.dnn (the same OpenCV as the C++ side) reproduces PyTorch within 1e-3.
"""

import argparse
import os

import cv2
import numpy as np
import torch

import model
import panorama_data as pd

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "../.."))


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--checkpoint", default="/tmp/geomr-inpaint-train/checkpoint.pt")
    p.add_argument("--out", default=os.path.join(ROOT, "data/models/inpainting.onnx"))
    p.add_argument("--test-dir", default=os.path.join(ROOT, "tests/data/environment"))
    p.add_argument("--test-panorama", default=os.path.join(
        ROOT, "../shared/data/panoramas/train/blocky_photo_studio_1k.hdr"))
    a = p.parse_args()

    ck = torch.load(a.checkpoint, map_location="cpu")
    gen = model.Generator()
    gen.load_state_dict(ck["gen"])
    gen.eval()
    print(f"checkpoint {a.checkpoint}: iteration {ck['iter']}")

    dummy = torch.zeros(1, 4, pd.NET_H, pd.NET_W)
    os.makedirs(os.path.dirname(a.out), exist_ok=True)
    tmp = a.out + ".tmp"
    torch.onnx.export(gen, dummy, tmp, opset_version=11, input_names=["input"],
                      output_names=["output"], do_constant_folding=True)
    os.replace(tmp, a.out)
    print(f"wrote {a.out} ({os.path.getsize(a.out) / 1e6:.1f} MB)")

    # Fixed test pair: a real panorama's tone values and a Perlin mask, both exact in 8 bits.
    os.makedirs(a.test_dir, exist_ok=True)
    rgb = pd.load_hdr_rgb(a.test_panorama)
    small = cv2.resize(rgb, (pd.NET_W, pd.NET_H), interpolation=cv2.INTER_AREA)
    mask = pd.perlin_mask(np.random.default_rng(1234), 0.45, 0.45)
    tone = pd.to_tone(small, pd.exposure_scale(small, mask > 0.5))
    filled = pd.pull_push(tone, mask)  # the network input: holes pre-filled by pull-push
    tone8 = np.round(filled * 255).astype(np.uint8)
    mask8 = (mask * 255).astype(np.uint8)
    cv2.imwrite(os.path.join(a.test_dir, "onnx_input_tone.png"), tone8[:, :, ::-1])
    cv2.imwrite(os.path.join(a.test_dir, "onnx_input_mask.png"), mask8)
    t = tone8.astype(np.float32) / 255
    m = (mask8 > 0).astype(np.float32)
    x = np.concatenate([2 * t - 1, m[..., None]], -1).transpose(2, 0, 1)[None]
    with torch.no_grad():
        y = gen(torch.from_numpy(np.ascontiguousarray(x))).numpy()
    # The output is not bounded (input + correction); the C++ side clamps it to [-1, 1].
    expected16 = np.round((np.clip(y[0].transpose(1, 2, 0), -1, 1) + 1) / 2 * 65535).astype(
        np.uint16)
    cv2.imwrite(os.path.join(a.test_dir, "onnx_expected.png"), expected16[:, :, ::-1])

    # A network that corrects nothing (output = its RGB input): with it Inpainter::complete must
    # reproduce the pull-push baseline, which the C++ test checks.
    class Identity(torch.nn.Module):
        def forward(self, inp):
            return inp[:, :3] * 1.0

    identity_path = os.path.join(a.test_dir, "identity_inpainting.onnx")
    torch.onnx.export(Identity(), dummy, identity_path, opset_version=11, input_names=["input"],
                      output_names=["output"])

    net = cv2.dnn.readNetFromONNX(a.out)
    net.setInput(np.ascontiguousarray(x))
    y_cv = net.forward()
    diff = float(np.abs(y_cv - y).max())
    print(f"cv2.dnn {cv2.__version__} vs PyTorch: max |diff| = {diff:.2e}")
    if diff > 1e-3:
        raise SystemExit("OpenCV DNN does not reproduce PyTorch within 1e-3")


if __name__ == "__main__":
    main()
