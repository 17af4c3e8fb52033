"""``python -m uvg_ros.ros.bag ACTION ...``: the same as ``uvg-ros bag``."""

import sys

from uvg_ros.ros.bag.recovery import main

sys.exit(main())
