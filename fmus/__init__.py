"""quadcosim.fmus."""
