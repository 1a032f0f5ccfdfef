"""quadcosim.orchestrator."""
