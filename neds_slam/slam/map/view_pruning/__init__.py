"""View-consistency pruning: the paper's Virtual Camera View Pruning (VCVP) and its Real Camera View
Pruning baseline (RCVP); docs/vcvp.md.

virtual_cameras: the orbited cameras; consistency: the outlier test; fade: the opacity degradation that
lets the low-opacity rule remove the outliers.
"""

from neds_slam.slam.map.view_pruning.consistency import ViewConsistency, inconsistent, judging_mask
from neds_slam.slam.map.view_pruning.fade import OpacityFade
from neds_slam.slam.map.view_pruning.virtual_cameras import (CONFIGURATIONS, VIRTUAL_CAMERAS, focal_depth_m,
                                                    orbit_about_focal_point, virtual_cameras)

__all__ = ["CONFIGURATIONS", "VIRTUAL_CAMERAS", "OpacityFade", "ViewConsistency", "focal_depth_m", "inconsistent",
           "judging_mask", "orbit_about_focal_point", "virtual_cameras"]
