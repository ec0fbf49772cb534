from lap_warp.cli_args import run_main
from lap_warp.reproduce import main

run_main(main)
