"""The KUKA RSI link: messages, the real-time servo runner and a controller emulator.

* :mod:`~smcvs.rsi.config` reads the controller's ``EthernetConfig.xml``.
* :mod:`~smcvs.rsi.messages` parses ``<Rob>`` datagrams and writes ``<Sen>`` replies.
* :mod:`~smcvs.rsi.safety` double-integrates accelerations within joint and step limits.
* :mod:`~smcvs.rsi.runner` is the PC side (server, control and vision threads), with
  :mod:`~smcvs.rsi.setup` (what it is given), :mod:`~smcvs.rsi.servo_core` (one datagram, no
  sockets) and :mod:`~smcvs.rsi.report` (what happened).
* :mod:`~smcvs.rsi.emulator` plays the controller side on loopback.
"""

from .config import RsiConfig, default_config_path, load_config, parse_config
from .emulator import EmulatorCore, EmulatorReport, RsiEmulator
from .messages import RobotState, RsiCodec, RsiMessageError, SensorReply
from .report import RunReport
from .runner import ServoRunner
from .safety import CommandIntegrator, SafetyLimits
from .servo_core import ServoCore
from .setup import RunnerOptions, ServoSetup

__all__ = ["RsiConfig", "load_config", "parse_config", "default_config_path", "RsiCodec",
           "RobotState", "SensorReply", "RsiMessageError", "SafetyLimits", "CommandIntegrator",
           "ServoSetup", "RunnerOptions", "ServoCore", "ServoRunner", "RunReport",
           "EmulatorCore", "RsiEmulator", "EmulatorReport"]
