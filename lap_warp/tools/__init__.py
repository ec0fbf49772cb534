"""Command-line tools: the benchmark (``bench``), experiment grids (``sweep``)
and their tables and plots (``report``)."""
