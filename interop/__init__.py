"""quadcosim.interop: SSP (System Structure and Parameterization) export and import."""
