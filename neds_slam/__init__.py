"""neds_slam: dense semantic RGB-D SLAM (NEDS-SLAM) on the wsplat Gaussian-splatting renderer."""

__version__ = "0.1.0"
