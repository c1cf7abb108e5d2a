"""The project's file formats, one module per format, each with its document.

``formats.campaign`` (``triadcal-campaign/1``, docs/formats/campaign.md),
``formats.truth`` (``triadcal-truth/1``, docs/formats/truth.md),
``formats.calibration`` (``triadcal-calibration/1``, docs/formats/calibration.md),
``formats.dh_model`` (``triadcal-dh/1``, docs/formats/dh-model.md) and
``formats.atomic`` (writing files and folders so that no reader ever sees a
half-written one).

This package sits at the bottom of the dependency graph with ``kinematics``:
it imports numpy, PyYAML, pyarrow and ``kinematics`` only.
"""
