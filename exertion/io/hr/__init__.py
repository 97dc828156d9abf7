"""Heart-rate logs: one ``HeartRateLog`` whatever the monitor wrote.

``read_hr_log`` detects the format from the file's content.
"""

from exertion.io.hr.log import HeartRateLog, HRLogError, Series
from exertion.io.hr.detect import read_hr_log, detect_format

__all__ = ["HeartRateLog", "HRLogError", "Series", "read_hr_log", "detect_format"]
