"""quadcosim.analysis."""
