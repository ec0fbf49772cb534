import sys

from lap_warp.prior.fit import main

sys.exit(main())
