"""``python -m sb3_ddpg_ext.zoo train | enjoy | plot_train ...``: register ``ddpg_ext``, then the Zoo's own script."""

import sys

from sb3_ddpg_ext.zoo import main

sys.exit(main())
