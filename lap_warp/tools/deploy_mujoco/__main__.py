"""``python deploy_mujoco EXPORT_DIR`` (this folder, copied beside an export) or
``python -m lap_warp.tools.deploy_mujoco EXPORT_DIR``."""

import sys

if __package__:
    from .cli import main
else:  # run as a folder: Python put the folder itself on the path, so import it as a package from above
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    from importlib import import_module

    main = import_module(f"{Path(__file__).resolve().parent.name}.cli").main

sys.exit(main())
