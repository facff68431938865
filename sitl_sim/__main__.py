"""``python -m sitl_sim`` = ``ferry-sitl``."""

import sys

from sitl_sim.cli import main

sys.exit(main())
