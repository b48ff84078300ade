"""What the campaigns share (the Monte Carlo campaign, the benchmark): the folder that makes
them resumable (`store`) and the execution of their tasks, serially or on Dask (`execution`)."""
