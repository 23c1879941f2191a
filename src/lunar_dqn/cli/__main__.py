"""``python -m lunar_dqn.cli``: the command line."""

import sys

from lunar_dqn.cli.commands import main

sys.exit(main())
