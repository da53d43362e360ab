"""``python -m sb3_ddpg_ext.cli``: the ``sb3-ddpg-ext`` command."""

import sys

from sb3_ddpg_ext.cli import main

sys.exit(main())
