"""Monte Carlo robustness campaigns: specification, member runs, results.

Pure numpy/scipy/pyarrow: no rclpy, no Dask. ``smrac_ros.tools.campaign`` dispatches the chunks
of ``runner`` on a Dask cluster and writes them with ``store``.
"""
