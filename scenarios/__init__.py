"""The packaged scenario and campaign files (data only): ``quadcosim scenarios`` lists them,
``quadcosim run NAME`` runs one, ``quadcosim init DIR`` copies them out for editing
(quadcosim.paper.catalogue)."""
