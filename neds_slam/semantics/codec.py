"""The code encoder (32 SCFF channels -> a D-d code in [0, 1]) and the decoder (a code -> class logits).

Both are per-pixel MLPs on channels-last rows [P, channels]. The encoder's sigmoid keeps codes in [0, 1]
(the paper's F3_scff), which the map's optimiser keeps them in too.
"""

from __future__ import annotations

import torch
from torch import nn

from neds_slam.semantics.scff import FUSED_CHANNELS


class CodeEncoder(nn.Module):
    """MLP 32 -> hidden -> code_dim with a sigmoid."""

    def __init__(self, code_dim: int = 3, hidden: int = 16):
        super().__init__()
        if code_dim < 1:
            raise ValueError(f"code_dim: must be >= 1, got {code_dim}")
        self.net = nn.Sequential(nn.Linear(FUSED_CHANNELS, hidden), nn.ReLU(inplace=True), nn.Linear(hidden, code_dim))

    def forward(self, fused: torch.Tensor) -> torch.Tensor:
        """[P, 32] -> [P, code_dim] in (0, 1)."""
        return torch.sigmoid(self.net(fused))

    def logits_and_codes(self, fused: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(pre-sigmoid values, codes), both [P, code_dim]: training penalises the former's size, which
        keeps codes off the sigmoid's flat ends (at 0 and 1 a 3-d code has only 8 corners for all the
        classes, and classes that share a corner are lost)."""
        z = self.net(fused)
        return z, torch.sigmoid(z)


class CodeDecoder(nn.Module):
    """MLP code_dim -> hidden -> num_classes (logits; class 0, unlabeled, is never a prediction)."""

    def __init__(self, code_dim: int, num_classes: int, hidden: int = 32):
        super().__init__()
        if num_classes < 2:
            raise ValueError(f"num_classes: need the unlabeled class 0 and at least one more, got {num_classes}")
        self.code_dim, self.num_classes = int(code_dim), int(num_classes)
        self.net = nn.Sequential(nn.Linear(code_dim, hidden), nn.ReLU(inplace=True), nn.Linear(hidden, num_classes))

    def forward(self, codes: torch.Tensor) -> torch.Tensor:
        """[P, code_dim] -> [P, num_classes] logits."""
        return self.net(codes)

    @torch.no_grad()
    def classes(self, codes: torch.Tensor) -> torch.Tensor:
        """[..., code_dim] -> [...] int64 class ids in 1 .. num_classes - 1 (the best labelled class)."""
        logits = self(codes.reshape(-1, self.code_dim).float())
        return (logits[:, 1:].argmax(dim=1) + 1).reshape(codes.shape[:-1])
