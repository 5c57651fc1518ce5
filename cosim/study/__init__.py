"""Studies over runs: reading run and sweep directories, sweeps on Dask, metrics, reports, figures."""
