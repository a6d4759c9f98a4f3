"""Many flights: a sweep's spec, its executor on Dask distributed, its results table."""
