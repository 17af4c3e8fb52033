"""``python -m uvg_ros.cli``: the same as the ``uvg-ros`` console script."""

import sys

from uvg_ros.cli.main import main

sys.exit(main())
