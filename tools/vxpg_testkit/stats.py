"""Image statistics shared by the tests (which assert on them) and the benchmarks (which report
them), so that a bound a test checks and the number a benchmark prints are the same quantity.

Images are (H, W, 3) float arrays. scipy and flip_evaluator are imported by the functions that use
them, so a module needing only relMSE does not pull them in.
"""
import numpy as np


def block_means(img, b=8):
    """Means of the b x b pixel blocks; rows and columns past the last whole block are dropped."""
    h, w = img.shape[:2]
    h2, w2 = h // b * b, w // b * b
    x = img[:h2, :w2]
    return x.reshape(h2 // b, b, w2 // b, b, *x.shape[2:]).mean(axis=(1, 3))


def chi2_sf(stat, dof):
    from scipy.stats import chi2
    return float(chi2.sf(stat, dof))


def two_sample_block_test(a_runs, b_runs, b=8, alpha=0.01):
    """Welch-style test per block over independent replicate renders (lists of (H,W,3) images).
    Returns (worst |t|, critical t with Bonferroni correction, number of blocks)."""
    from scipy.stats import t as tdist
    A = np.stack([block_means(x, b) for x in a_runs])
    B = np.stack([block_means(x, b) for x in b_runs])
    na, nb = len(a_runs), len(b_runs)
    va, vb = A.var(axis=0, ddof=1) / na, B.var(axis=0, ddof=1) / nb
    se = np.sqrt(va + vb) + 1e-12
    tstat = np.abs(A.mean(0) - B.mean(0)) / se
    dof = (va + vb) ** 2 / (va ** 2 / (na - 1) + vb ** 2 / (nb - 1) + 1e-30)
    dof = np.maximum(dof, 1.0)
    m = tstat.size
    crit = tdist.ppf(1 - alpha / (2 * m), dof)
    return tstat, crit, m


def rel_mse(img, ref, eps=0.01, trim=0.0):
    """Relative MSE, mean over pixels of mean over channels (img - ref)^2 / (ref^2 + eps); with
    trim > 0 the largest fraction `trim` of the per-pixel errors (fireflies) is left out."""
    err = ((img - ref) ** 2 / (ref ** 2 + eps)).mean(axis=-1).ravel()
    if trim > 0:
        k = int(len(err) * (1 - trim))
        err = np.partition(err, k)[:k]
    return float(err.mean())


def flip_ldr(img, ref):
    """Mean LDR FLIP after the protocol's tone map sRGB(clip(0.18 / mean(ref) * x))."""
    import flip_evaluator
    s = 0.18 / max(float(ref.mean()), 1e-8)

    def tm(x):
        x = np.clip(x * s, 0, 1)
        return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055).astype(np.float32)
    return float(flip_evaluator.evaluate(tm(ref), tm(img), "LDR")[1])
