"""quadcosim.campaigns: robustness campaigns of many co-simulations on Dask."""
