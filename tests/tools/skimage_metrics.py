#!/usr/bin/python3
"""Reference image metrics from scikit-image (Debian's python3-skimage 0.19), for tests/test_metrics.cpp.

usage: skimage_metrics.py A1.png B1.png [A2.png B2.png ...]  ->  per pair, key=value lines with the
same keys as `amortile compare`, then a line "--".
SSIM with the parameters of ../shared/docs/METRICS.md; Delta E on skimage's rgb2lab (D65).
Images must be opaque RGB(A)."""
import sys

import numpy as np
import skimage.color
import skimage.io
import skimage.metrics


def rgb(path):
    img = skimage.io.imread(path)
    if img.ndim == 2:
        img = np.stack([img] * 3, axis=-1)
    if img.shape[-1] == 4:
        assert (img[..., 3] == 255).all(), f"{path} is not opaque"
        img = img[..., :3]
    return img


for i in range(1, len(sys.argv), 2):
    a, b = rgb(sys.argv[i]), rgb(sys.argv[i + 1])
    ssim = skimage.metrics.structural_similarity(a, b, channel_axis=-1, gaussian_weights=True, sigma=1.5,
                                                 use_sample_covariance=False, data_range=255)
    la, lb = skimage.color.rgb2lab(a), skimage.color.rgb2lab(b)
    de76 = skimage.color.deltaE_cie76(la, lb)
    de00 = skimage.color.deltaE_ciede2000(la, lb)
    print(f"ssim={ssim:.12f}")
    print(f"delta_e76_mean={de76.mean():.12f}")
    print(f"delta_e00_mean={de00.mean():.12f}")
    print(f"share_de76_ge2={(de76 >= 2).mean():.12f}")
    print(f"share_de76_ge4={(de76 >= 4).mean():.12f}")
    print("--")
