"""The degradation of outliers' opacity over the mapping iterations that follow their detection.

Rule: an outlier's opacity is multiplied by fade_to ** (1 / iterations) after every Adam step of the
mapping call that found it, so it ends the call at fade_to (0.001 by default) times its opacity, below the
low-opacity rule's threshold, which removes it with the call's closing prune. Why fade rather than delete
at once: while it fades, the same iterations let the Gaussians around and behind it take over the pixels it
covered, so removing it leaves no hole in the keyframes' renders (a hole would next be densified and, in
tracking, read as a mismatch). The fade is nearly, not quite, a verdict: Adam moves an opacity logit by at
most about its learning rate (0.05) per step, so over 20-40 iterations the loss can raise it by 1-2 against
the fade's ln(fade_to) = -6.9; an outlier that the images strongly need can end just above the threshold
and survive. The caution belongs in the test (consistency.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import math

import torch

from neds_slam.slam.map.gaussian_map import GaussianMap


@dataclass
class OpacityFade:
    """Fades the opacity of the Gaussians in `mask` by `factor` per mapping iteration.

    Attributes:
        mask: [N] bool, rows of the map (kept aligned through `keep` when the map is compacted).
        factor: per-iteration opacity multiplier in (0, 1).
    """

    mask: torch.Tensor
    factor: float

    @classmethod
    def over(cls, mask: torch.Tensor, fade_to: float, iterations: int) -> "OpacityFade":
        """The fade that brings the masked opacities to `fade_to` x theirs over `iterations` steps."""
        if not 0.0 < fade_to < 1.0:
            raise ValueError(f"fade_to: expected a factor in (0, 1), got {fade_to}")
        return cls(mask, fade_to ** (1.0 / max(1, iterations)))

    def apply(self, gmap: GaussianMap) -> None:
        """One iteration's fade, in place on the map's opacity logits (no host read)."""
        logits = gmap.opacity_logits
        if self.mask.shape != logits.shape:
            raise ValueError(f"OpacityFade: mask of {self.mask.shape[0]} rows for a map of {logits.shape[0]}")
        # logit(sigmoid(l) * f) = log(o f) - log(1 - o f), with log o = -softplus(-l); log(1 - e^x) as
        # log(-expm1(x)), exact where x is near 0 (o f near 1), where log1p(-exp(x)) rounds to log(0).
        log_faded = -torch.nn.functional.softplus(-logits) + math.log(self.factor)
        faded = log_faded - torch.log(-torch.expm1(log_faded))
        logits.copy_(torch.where(self.mask, faded, logits))

    def keep(self, kept: torch.Tensor) -> None:
        """Follow the map's compaction to the rows in `kept` ([N] bool)."""
        self.mask = self.mask[kept]
