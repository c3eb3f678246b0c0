"""smrac_ros: Structured Model Reference Adaptive Control (Subbarao & Junkins) for ROS 2.

Packages
--------
core        the paper's law, generic over the class  sigma' = J(sigma) omega,
            omega' = A g + B u + H + d  (pure numpy/scipy)
systems     the members of the class as systems, the class's laws and hardware, the sampled-data loop
aircraft    a shipped system: the paper's F/A-18-like airplane, and JSBSim's F-16
spacecraft  a shipped system: a rigid spacecraft (MRP attitude), and Basilisk's hub
campaign    Monte Carlo robustness campaigns: specification, member runs, results
nodes       the ROS 2 nodes: plant, reference, controller
ros         what every node shares: messages, QoS, parameters, recording
tools       the command-line tools and their helpers
"""

__version__ = "0.1.0"
