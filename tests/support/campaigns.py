"""Synthetic campaigns for the tests: closed-form, seeded, with known
answers (:mod:`triadcal.identification.testing.synthetic`).

One short protocol that the reader's and the commands' tests vary with
:func:`short_protocol`, and the two ways a test takes a campaign: in
memory (:func:`synthetic`) or written to a folder as a user's would be
(:func:`write_synthetic`). Units: m, rad, s, m/s^2; lines in S0.
"""

import dataclasses
import re

import pytest

from support import REST_FORCE
from triadcal.formats.campaign import read_campaign, write_campaign
from triadcal.formats.campaign_csv import EXACT_PRECISION
from triadcal.formats.campaign_data import Campaign
from triadcal.formats.campaign_errors import CampaignFormatError
from triadcal.identification.testing.synthetic import SyntheticProtocol, synthetic_campaign

#: A protocol of a few seconds a test: three 1-deg static steps and a 40-deg
#: cosine move at 2 Hz (assumption: the least that every check of the reader
#: and of the commands sees; the accuracy tests use longer ones).
SHORT_PROTOCOL = SyntheticProtocol(
    n_steps=3,
    move_s=0.2,
    settle_s=0.5,
    collect_s=0.5,
    settle_amplitude_m_s2=0.0,
    dynamic="cosine",
    f0_hz=2.0,
    theta_s_deg=40.0,
    rest_s=0.3,
)


#: A noise-free-friendly protocol: six 1-deg static steps and a degree-5
#: rest-to-rest move of 150 deg over 2 s, which a degree-5 Savitzky-Golay
#: encoder smoothing reproduces exactly (assumption: the exact-input tests'
#: case).
QUINTIC_PROTOCOL = SyntheticProtocol(
    n_steps=6,
    move_s=0.2,
    settle_s=0.3,
    collect_s=0.5,
    settle_amplitude_m_s2=0.0,
    dynamic="quintic",
    dynamic_duration_s=2.0,
    theta_s_deg=150.0,
)


def short_protocol(**changes) -> SyntheticProtocol:
    """SHORT_PROTOCOL with ``changes`` (SyntheticProtocol's fields)."""
    return dataclasses.replace(SHORT_PROTOCOL, **changes)


def synthetic(lines, *, seed, protocol=SHORT_PROTOCOL, f0=REST_FORCE, noise_std_m_s2=1e-3):
    """The campaign (in memory) of ``lines`` (list of (direction, point)
    in S0) with rest force ``f0`` (m/s^2 in S0), white noise of
    ``noise_std_m_s2`` per sample drawn from ``seed``."""
    return as_campaign(
        *synthetic_campaign(
            lines, f0=f0, protocol=protocol, noise_std_m_s2=noise_std_m_s2, seed=seed
        )
    )


def write_synthetic(
    folder,
    lines,
    *,
    seed,
    protocol=SHORT_PROTOCOL,
    f0=REST_FORCE,
    noise_std_m_s2=1e-3,
    extra=None,
    precision=EXACT_PRECISION,
):
    """:func:`synthetic`'s campaign written to ``folder`` (campaign.yaml with
    ``extra`` keys, every value read back exactly by default); returns
    (robot, sensor, tests, truth)."""
    robot, sensor, tests, truth = synthetic_campaign(
        lines, f0=f0, protocol=protocol, noise_std_m_s2=noise_std_m_s2, seed=seed
    )
    write_campaign(str(folder), robot, sensor, tests, truth, extra, precision=precision)
    return robot, sensor, tests, truth


def as_campaign(robot, sensor, tests, truth):
    """A campaign in memory from a generator's (robot, sensor, tests, truth)."""
    return Campaign(path="synthetic", robot=robot, sensor=sensor, tests=tests, truth=truth, raw={})


def assert_refused(folder, *patterns):
    """Reading ``folder`` raises CampaignFormatError whose message holds every
    regular expression of ``patterns`` and no numpy type names; returns it."""
    with pytest.raises(CampaignFormatError) as info:
        read_campaign(str(folder))
    msg = str(info.value)
    for p in patterns:
        assert re.search(p, msg), f"{p!r} not in {msg!r}"
    assert "np." not in msg and "float64" not in msg, msg
    return msg
