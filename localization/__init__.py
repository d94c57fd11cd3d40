"""Localization on a prior map: a scan from depth and an AMCL-class particle filter.

Pure NumPy/SciPy; knows nothing of PyBullet, serial ports, nav or tracking (it
takes arrays, poses and an occupancy grid). Parameter names and defaults follow
Nav2's ``nav2_amcl`` so a ROS user recognizes them (see docs/localization.md).

Modules:

* :mod:`apfnav.localization.scan`: ``depth_to_scan`` (depthimage_to_laserscan style),
  beam subsampling, beams on tracked movers;
* :mod:`apfnav.localization.field`: ``LikelihoodField`` from the map's distance transform;
* :mod:`apfnav.localization.motion`: odometry deltas and the sample motion models
  (differential, omni) with ``alpha1..alpha5``;
* :mod:`apfnav.localization.resample`: low-variance (systematic) resampling, KLD limit;
* :mod:`apfnav.localization.cluster`: pose estimate from the heaviest particle cluster;
* :mod:`apfnav.localization.amcl`: ``AmclParams`` and ``Amcl``, the filter.
"""

from apfnav.localization.amcl import Amcl, AmclParams
from apfnav.localization.field import LikelihoodField
from apfnav.localization.scan import Scan, depth_to_scan

__all__ = ["Amcl", "AmclParams", "LikelihoodField", "Scan", "depth_to_scan"]
