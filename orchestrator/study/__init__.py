"""Parameter studies (issue 7): study files, runs on dask.distributed, sensitivity (seed 001
App. A.1), response surfaces, self-organizing maps (seed 001 App. A.2) and their plots."""
