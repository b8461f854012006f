"""The code encoder (32 SCFF channels -> a D-d code in [0, 1]) and the decoders (a code -> class logits).

All work on channels-last rows [P, channels]. The encoder's sigmoid keeps codes in [0, 1] (the paper's
F3_scff), which the map's optimiser keeps them in too. The decoder is either the fixed code book (the
default: docs/semantics.md, "Issue 27: findings") or a learnt MLP (the 32-d features' only decoder).
"""

from __future__ import annotations

import functools

import torch
from torch import nn

from neds_slam.semantics.palette import palette
from neds_slam.semantics.scff import FUSED_CHANNELS

PALETTE_MIN_SPACING_SHARE = 0.5
"""`resolve_layout`'s "auto" takes the palette while its closest two colours are at least this share of the
sphere's spacing for the same classes (16 classes: 0.27 against 0.33; 24: 0.06 against 0.28)."""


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


CODE_BOOK_SHARPNESS = 4.0
"""A code book's logits are -|s - p_k|^2 / (2 sigma^2) with sigma = spacing / CODE_BOOK_SHARPNESS (spacing the
smallest distance between two points): at a class's point the nearest other class's logit is lower by
CODE_BOOK_SHARPNESS^2 / 2 = 8 (softmax 0.9997), and half-way to it the two are equal."""

CODE_BOOK_RADIUS = 0.4
"""The labelled classes' points lie on the sphere of this radius about the centre of [0, 1]^D: codes stay
in [0.1, 0.9], off the encoder sigmoid's flat ends."""

_REPULSION_STEPS = 400


@functools.lru_cache(maxsize=16)
def _sphere_points(code_dim: int, count: int) -> torch.Tensor:
    """`count` unit vectors of R^code_dim spread evenly (minimum energy sum 1 / d^2, by projected gradient
    steps from a seeded start, in float64 on the CPU): the same on every machine for given arguments."""
    if code_dim == 1:
        return torch.tensor([[-1.0], [1.0]], dtype=torch.float64)[:count]
    generator = torch.Generator().manual_seed(code_dim * 1000 + count)
    points = torch.randn(count, code_dim, generator=generator, dtype=torch.float64)
    points = points / points.norm(dim=1, keepdim=True)
    for step in range(_REPULSION_STEPS):
        difference = points[:, None] - points[None]
        squared = difference.square().sum(-1) + torch.eye(count, dtype=torch.float64)
        push = (difference / squared.square()[..., None]).sum(1)
        push = push - (push * points).sum(1, keepdim=True) * points  # along the sphere
        length = push.norm(dim=1, keepdim=True).clamp_min(1e-12)
        points = points + (0.1 / (1 + step / 50)) * push / length.max()
        points = points / points.norm(dim=1, keepdim=True)
    return points


def resolve_layout(layout: str, code_dim: int, num_classes: int) -> str:
    """The code book layout to build for a configured one (CodeBookLayout's values): "auto" becomes
    "palette" for 3-d codes whose palette stays spread (PALETTE_MIN_SPACING_SHARE), else "sphere"; the
    others are returned as given."""
    if layout != "auto":
        return layout
    if code_dim != 3:
        return "sphere"
    _, palette_spacing = code_book_points(3, num_classes, layout="palette")
    _, sphere_spacing = code_book_points(3, num_classes, layout="sphere")
    return "palette" if palette_spacing >= PALETTE_MIN_SPACING_SHARE * sphere_spacing else "sphere"


def code_book_points(code_dim: int, num_classes: int, *, layout: str) -> tuple[torch.Tensor, float]:
    """The code book of num_classes classes in [0, 1]^code_dim and its spacing (the smallest distance
    between two points). `layout` "sphere": `sphere_points`; "palette": the label colours of
    neds_slam.semantics.palette (class 0 black), for code_dim 3 only. Deterministic: a saved map decodes the
    same everywhere.

    Returns:
        (points [num_classes, code_dim] float32, spacing).
    """
    if layout == "sphere":
        return sphere_points(code_dim, num_classes)
    if layout != "palette":
        raise ValueError(f"unknown code book layout {layout!r} (palette or sphere; resolve_layout turns auto into one)")
    if code_dim != 3:
        raise ValueError(f"the palette code book is 3-d (RGB), not {code_dim}-d: use the sphere layout")
    points = torch.from_numpy(palette(num_classes)).double()
    distances = torch.cdist(points, points) + torch.eye(num_classes, dtype=torch.float64)
    spacing = float(distances.min())
    if spacing <= 0.0:
        raise ValueError(f"the palette has two equal colours for {num_classes} classes: use the sphere layout")
    return points.float(), spacing


def sphere_points(code_dim: int, num_classes: int) -> tuple[torch.Tensor, float]:
    """The code book of num_classes classes in [0, 1]^code_dim: unlabeled (class 0) at the centre, the
    labelled classes spread evenly on the sphere of radius CODE_BOOK_RADIUS about it; and the spacing
    (the smallest distance between two points). The centre is where an untrained encoder's codes (sigmoid
    of about 0) and blends of distant codes fall: no labelled class owns it, and as the unlabeled class
    never gets a target the cross-entropy pushes codes out of it. Deterministic: a saved map decodes the
    same everywhere.

    Returns:
        (points [num_classes, code_dim] float32, spacing).
    """
    labelled = num_classes - 1
    if code_dim < 1 or labelled < 1:
        raise ValueError(f"code_dim must be >= 1 and num_classes >= 2, got {code_dim}, {num_classes}")
    if code_dim == 1 and labelled > 2:
        raise ValueError(f"a 1-d code book holds 2 labelled classes, not {labelled}: raise semantics.code_dim")
    directions = _sphere_points(code_dim, labelled)
    points = torch.cat([torch.zeros(1, code_dim, dtype=torch.float64), CODE_BOOK_RADIUS * directions]) + 0.5
    distances = torch.cdist(points, points) + torch.eye(num_classes, dtype=torch.float64)
    return points.float(), float(distances.min())


class CodeBookDecoder(nn.Module):
    """The fixed decoder: class k owns the point p_k of [0, 1]^code_dim (`code_book_points`), and a code's
    logits are -|s - p_k|^2 / (2 sigma^2). It has no parameters: a code stored in the map at the first
    keyframe means the same class at the last, and no class can lose its region of the code space to
    classes seen more often (as a learnt 3-d decoder let happen)."""

    def __init__(self, code_dim: int, num_classes: int, *, layout: str):
        super().__init__()
        if num_classes < 2:
            raise ValueError(f"num_classes: need the unlabeled class 0 and at least one more, got {num_classes}")
        self.code_dim, self.num_classes, self.layout = int(code_dim), int(num_classes), layout
        points, spacing = code_book_points(self.code_dim, self.num_classes, layout=layout)
        self.register_buffer("points", points, persistent=False)
        self.spacing = spacing
        self.inverse_two_sigma_sq = 0.5 * (CODE_BOOK_SHARPNESS / spacing) ** 2

    def forward(self, codes: torch.Tensor) -> torch.Tensor:
        """[P, code_dim] -> [P, num_classes] logits."""
        # |s|^2 - 2 s.p + |p|^2 by one matrix product: no [P, C, D] intermediate.
        squared = (codes.square().sum(dim=1, keepdim=True) - 2.0 * codes @ self.points.T
                   + self.points.square().sum(dim=1)[None])
        return -self.inverse_two_sigma_sq * squared.clamp_min(0.0)

    @torch.no_grad()
    def classes(self, codes: torch.Tensor) -> torch.Tensor:
        """[..., code_dim] -> [...] int64 class ids in 1 .. num_classes - 1 (the nearest labelled class)."""
        logits = self(codes.reshape(-1, self.code_dim).float())
        return (logits[:, 1:].argmax(dim=1) + 1).reshape(codes.shape[:-1])


def make_decoder(kind: str, code_dim: int, num_classes: int, hidden: int, *, code_book: str) -> nn.Module:
    """The decoder of `kind` ('code_book' or 'mlp', CodeDecoderKind's values); `code_book` is the code
    book's layout, resolved ("palette" or "sphere", `resolve_layout`; unused by the MLP)."""
    if kind == "code_book":
        return CodeBookDecoder(code_dim, num_classes, layout=code_book)
    if kind == "mlp":
        return CodeDecoder(code_dim, num_classes, hidden)
    raise ValueError(f"unknown decoder kind {kind!r} (code_book or mlp)")
