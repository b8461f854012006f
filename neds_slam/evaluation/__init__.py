"""Scoring a SLAM run: trajectory error (ATE), image quality (PSNR, SSIM, depth L1, LPIPS), semantics (mIoU),
and TUM-format trajectory files. See docs/datasets.md for the exact definitions."""
