"""The grfsim job service: a FastAPI REST API over a durable SQLite job store, with jobs
run by local worker processes or on a Dask cluster.  Start it with ``grfsim serve``."""
