"""Monte Carlo robustness campaigns (issue #13): specification, member runs, results.

Pure numpy/scipy/pyarrow: no rclpy, no Dask. ``smrac_ros.tools.campaign`` dispatches the chunks
of ``runner`` on a Dask cluster and writes them with ``store``.
"""
