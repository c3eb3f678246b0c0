"""The class's second member: a rigid spacecraft on MRPs (``system.name: spacecraft``). No rclpy here.

``mrp`` (kinematics and the shadow set), ``model`` (the structured model of the hub and its wheels),
``reference`` (slew, then a rotating frame), ``plant`` (our RK4), ``basilisk`` (Basilisk's hub and
its attitude laws, imported only when asked for), ``controller`` (SMRAC on it), ``simulate`` (a
run, and the spacecraft as a ``smrac_ros.systems.System``), ``report``.
"""
