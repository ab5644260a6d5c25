"""Parameter studies: study files, runs on dask.distributed, sensitivity ([Koutsovasilis]
App. A.1), response surfaces, self-organizing maps ([Koutsovasilis] App. A.2) and their plots."""
