"""The paper's mathematics, generic over the structured class (Eqs. 1-2). No rclpy here."""

from smrac_ros.core.model import StructuredModel
from smrac_ros.core.gains import SmracGains
from smrac_ros.core.law import SmracController, ErrorSignals, desired_acceleration, error_signals
from smrac_ros.core.adaptive import dead_zone_function

__all__ = [
    "StructuredModel",
    "SmracGains",
    "SmracController",
    "ErrorSignals",
    "error_signals",
    "desired_acceleration",
    "dead_zone_function",
]
