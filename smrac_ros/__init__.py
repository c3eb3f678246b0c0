"""smrac_ros: Structured Model Reference Adaptive Control (Subbarao & Junkins) for ROS 2.

Packages
--------
core      the paper's law, generic over the class  sigma' = J(sigma) omega,
          omega' = A g + B u + H + d  (pure numpy/scipy)
aircraft  the F/A-18-like example: parameters, 8-state model, maneuver
sim       in-process simulators (continuous and sampled-data)
"""

__version__ = "0.1.0"
