"""The prior's command under its former name: ``python -m lap_warp.learn.prior``
runs ``python -m lap_warp.prior`` (``lap_warp.prior.fit``)."""

import sys

from lap_warp.prior.fit import main

if __name__ == "__main__":
    sys.exit(main())
