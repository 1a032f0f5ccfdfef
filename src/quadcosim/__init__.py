"""quadcosim: FMI co-simulation of the Raffo–Ortega–Rubio (IFAC 2008) quadrotor control strategy.

Sub-packages
------------
quadcosim.models
    The mathematics of the paper: plant, E-SSPC, nonlinear H-infinity, trajectories, metrics.
quadcosim.fmus
    pythonfmu adapters exposing the models as FMI 2.0 co-simulation FMUs.
quadcosim.orchestrator
    The FMPy-based co-simulation master.
quadcosim.analysis
    Linear stability analysis with python-control.
"""

__version__ = "0.1.0"
