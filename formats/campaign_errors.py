"""The campaign reader's error and warning (``triadcal-campaign/1``)."""


class CampaignFormatError(ValueError):
    """A campaign folder does not follow ``triadcal-campaign/1``, or holds data
    that would give a wrong answer.

    The message names the file, the line and/or column, and what was expected.
    """


class CampaignWarning(UserWarning):
    """Suspicious but readable campaign data (clipped samples, time gaps)."""
