"""The semantic path of NEDS-SLAM: segmentation-head labels, 2D feature sources, the SCFF fusion network,
the code encoder and decoder, their online training, and decoding a map's rendered codes to classes.

Layering: this package uses wsplat only through neds_slam's map and render calls; the pipeline owns one
`SemanticSystem` per run (fusion.py), which the mapping loop asks for its semantic loss term.
"""

from neds_slam.semantics.palette import UNLABELED, label_colors, palette

__all__ = ["UNLABELED", "label_colors", "palette"]
