"""Context-encoder style generator and discriminator (docs/design.md section 9.4, Pathak et al. 2016), CPU-sized.

Generator: input 4 x 128 x 256 (tone-mapped RGB in [-1, 1] with the holes pre-filled by pull-push,
see panorama_data.pull_push, plus the known mask),
five 4x4 stride-2 convolutions (BN + LeakyReLU 0.2) down to 8 x 4, a bottleneck convolution over
the whole 8 x 4 map to a 1 x 1 code of BOTTLENECK filters (global context, the thesis' 4000-filter
bottleneck, sized for a CPU), back up by a transposed convolution, then five 4x4 stride-2
transposed convolutions (BN + ReLU) to 3 channels and tanh. Unlike the thesis' plain
encoder-decoder, each decoder stage also sees the encoder features of its resolution (U-Net skip
connections): the known pixels then reach the output at full detail. And the generator is
residual: its output is the input RGB (the pull-push fill) plus a learned correction, whose last
layer starts near zero, so an untrained network reproduces the pull-push baseline and training
only has to learn what pull-push gets wrong (structure and colour far from the hole border).
"""

import torch
import torch.nn as nn

ENC = [16, 32, 64, 128, 128]
BOTTLENECK = 192


def _down(cin, cout, bn=True):
    layers = [nn.Conv2d(cin, cout, 4, 2, 1, bias=not bn)]
    if bn:
        layers.append(nn.BatchNorm2d(cout))
    layers.append(nn.LeakyReLU(0.2, inplace=True))
    return nn.Sequential(*layers)


def _up(cin, cout):
    return nn.Sequential(nn.ConvTranspose2d(cin, cout, 4, 2, 1, bias=False), nn.BatchNorm2d(cout),
                         nn.ReLU(inplace=True))


class Generator(nn.Module):
    def __init__(self):
        super().__init__()
        chans = [4] + ENC
        self.down = nn.ModuleList(
            [_down(chans[i], chans[i + 1], bn=(i > 0)) for i in range(len(ENC))])
        self.bottleneck = nn.Sequential(
            nn.Conv2d(ENC[-1], BOTTLENECK, (4, 8), 1, 0, bias=False), nn.BatchNorm2d(BOTTLENECK),
            nn.LeakyReLU(0.2, inplace=True),
            nn.ConvTranspose2d(BOTTLENECK, ENC[-1], (4, 8), 1, 0, bias=False),
            nn.BatchNorm2d(ENC[-1]), nn.ReLU(inplace=True))
        ups = []
        for i in reversed(range(1, len(ENC))):
            ups.append(_up(2 * ENC[i], ENC[i - 1]))
        self.up = nn.ModuleList(ups)
        self.last = nn.ConvTranspose2d(2 * ENC[0], 3, 4, 2, 1)
        nn.init.normal_(self.last.weight, 0.0, 1e-3)
        nn.init.zeros_(self.last.bias)

    def forward(self, inp):
        x = inp
        skips = []
        for d in self.down:
            x = d(x)
            skips.append(x)
        x = self.bottleneck(x)
        for i, u in enumerate(self.up):
            x = u(torch.cat([x, skips[-1 - i]], 1))
        return inp[:, :3] + self.last(torch.cat([x, skips[0]], 1))


class Discriminator(nn.Module):
    """Conv stack to one value per image (real/fake logit); sees RGB and the mask."""

    def __init__(self):
        super().__init__()
        c = [4, 16, 32, 64, 128, 128]
        layers = []
        for i in range(5):
            layers.append(nn.Conv2d(c[i], c[i + 1], 4, 2, 1, bias=(i == 0)))
            if i > 0:
                layers.append(nn.BatchNorm2d(c[i + 1]))
            layers.append(nn.LeakyReLU(0.2, inplace=True))
        layers.append(nn.Conv2d(c[-1], 1, (4, 8), 1, 0))
        self.net = nn.Sequential(*layers)

    def forward(self, x):
        return self.net(x).view(-1)
