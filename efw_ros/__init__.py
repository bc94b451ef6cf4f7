"""efw_ros: closed-form structural dynamics of an elastic flapping wing driven by a servo.

The layers, each a sub-package whose ``__init__`` says what it may import (the import-linter
contracts in setup.cfg check it; docs/architecture.md draws it):

- ``cli``: the ``efw`` command and its sub-commands (top: may import everything below);
- ``analysis`` | ``paper`` | ``ros``: the offline analysis of a recorded bag, the paper's
  studies, and the ROS 2 nodes; independent of each other;
- ``interfaces`` | ``plotting``: what the nodes exchange as plain values (topic names, message
  contents), and the shared figure helpers;
- ``core``: the physics, with no ROS, rosbags or matplotlib import.
"""
__version__ = "0.1.0"

# in servo_node, wing_node, command_player and `efw record` only: a signal during the imports
# ends the process at once and cleanly (efw_ros.stopping, standard library only)
from .stopping import install_early as _install_early  # noqa: E402

_install_early()
