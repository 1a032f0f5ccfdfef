"""The native flavour of the FMUs: the same models as FMI 2.0 and FMI 3.0 FMUs in C, which
need nothing but the C runtime where they run (no Python).

* ``src/``: the FMI 2.0 and FMI 3.0 function layers (``fmi2Functions.c``, ``fmi3Functions.c``)
  over one core (``instance.c``: values, checks, state machine, life cycle, sampled-data rule,
  FMU states), written once for every FMU;
* ``include/model.h``: the hooks each model implements;
* ``<FMU>/model.c``: one per FMU, mapping value references to the models' C kernels
  (``models/native/``);
* :mod:`.generate`: each FMU's ``config.h`` and model descriptions, from the tables of
  ``fmus/variables.py`` that the pythonfmu adapters use too;
* :mod:`.build`: stages each FMU's ``sources/``, compiles them (Linux, and Windows with
  mingw-w64 when it is installed) and packs the ``.fmu`` files;
* :mod:`.documentation`: each FMU's ``documentation/index.html``.

This package does not import the pythonfmu adapters (``fmus/base.py``, ``*_fmu.py``) nor
pythonfmu, and they do not import it (tests/core/test_architecture.py).
"""
