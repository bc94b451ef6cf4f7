"""``python -m efw_ros.cli``: the ``efw`` command."""
import sys

from .main import main

sys.exit(main())
