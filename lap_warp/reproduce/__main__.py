from lap_warp.cli import run_main
from lap_warp.reproduce import main

run_main(main)
