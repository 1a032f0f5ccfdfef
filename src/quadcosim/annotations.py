"""The vendor annotation by which an FMU declares itself a sampled-data controller.

A digital controller that samples at a period of its own names the parameter holding that
period in its modelDescription.xml, in FMI 2.0::

    <VendorAnnotations><Tool name="quadcosim">
      <SampledData periodParameter="sample_time"/>
    </Tool></VendorAnnotations>

and in FMI 3.0 (whose annotations are the last element of the model description)::

    <Annotations><Annotation type="quadcosim">
      <SampledData periodParameter="sample_time"/>
    </Annotation></Annotations>

The master reads it to step the instance at that period and as sampled-data (docs/fmus.md).
The project's FMUs write it (``quadcosim.fmus.variables``, which carries its own copy of the two
names: the FMUs bundle no part of this package); a test reads it back from each built FMU.
"""

from __future__ import annotations

from xml.etree.ElementTree import fromstring

VENDOR_TOOL = "quadcosim"
SAMPLED_DATA_ELEMENT = "SampledData"


def sample_period_parameter(model_description: bytes) -> str | None:
    """The parameter holding the sample period, from the ``SampledData`` annotation of a
    modelDescription.xml; None for an FMU without it.

    Parameters
    ----------
    model_description : bytes
        The content of a modelDescription.xml (FMI 2.0 or 3.0).

    Returns
    -------
    str or None
        The name of that parameter (``sample_time`` for quadcosim's controllers).
    """
    root = fromstring(model_description)
    element = root.find(f"VendorAnnotations/Tool[@name='{VENDOR_TOOL}']/{SAMPLED_DATA_ELEMENT}")
    if element is None:  # FMI 3.0
        element = root.find(f"Annotations/Annotation[@type='{VENDOR_TOOL}']/"
                            f"{SAMPLED_DATA_ELEMENT}")
    return None if element is None else element.get("periodParameter") or None


__all__ = ["SAMPLED_DATA_ELEMENT", "VENDOR_TOOL", "sample_period_parameter"]
