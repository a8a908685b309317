"""Studies: sweep SPECs, the cases they stand for, wind, metrics, result tables, reports and plots, run on dask."""
