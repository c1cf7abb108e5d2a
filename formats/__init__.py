"""The project's file formats, one module per format, each with its document.

``formats.campaign`` (``triadcal-campaign/1``, docs/formats/campaign.md; its
tables are read by ``formats.campaign_table`` and checked by
``formats.campaign_checks``), ``formats.truth`` (``triadcal-truth/1``,
docs/formats/truth.md), ``formats.calibration`` (``triadcal-calibration/1``,
docs/formats/calibration.md), ``formats.dh_model`` (``triadcal-dh/1``,
docs/formats/dh-model.md), ``formats.plan`` (a plan folder) and
``formats.ros_bag`` (ROS bags to a campaign); ``formats.atomic`` writes files
and folders so that no reader ever sees a half-written one, and
``formats.yaml_lines`` reads YAML with line numbers for the messages.

This package sits at the bottom of the dependency graph with ``kinematics``:
of the project it imports ``kinematics`` only (third-party: numpy, scipy,
PyYAML, pyarrow, rosbags).
"""
