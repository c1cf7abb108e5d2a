"""A/D sampler: saturation and rounding as configured, -3 dB where
configured, sampling at the configured rate."""

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, Sine, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from triadcal.systems.ad_sampler import ADChannelParams, ADSampler, ADSamplerParams, triad_ad_params


def _one(cutoff, lo=-1.0, hi=1.0, bits=8):
    return ADChannelParams(name="c", cutoff_hz=cutoff, range_min=lo, range_max=hi, bits=bits)


def test_saturates_and_rounds_to_the_configured_codes():
    params = ADSamplerParams(
        channels=[_one(250.0), _one(250.0), _one(250.0), _one(250.0, lo=0.0, hi=100.0, bits=10)]
    )
    ad = ADSampler(params=params)
    ctx = ad.CreateDefaultContext()
    v = np.array([0.3, 5.0, -5.0, 37.0])
    ad.analog_input.FixValue(ctx, v)
    sim = Simulator(ad, ctx)
    sim.AdvanceTo(0.0101)  # filter settled (FIR at 250 Hz / 1 kHz)
    # 8 bits over [-1, 1]: lsb 1/128; 0.3 -> 166.4 lsb above -1 -> code 166.
    # 10 bits over [0, 100]: lsb 100/1024; 37 -> 378.88 -> code 379.
    codes = ad.codes_output.Eval(ctx)
    np.testing.assert_array_equal(codes, [166.0, 255.0, 0.0, 379.0])
    np.testing.assert_allclose(
        ad.sampled_output.Eval(ctx),
        [-1 + 166 / 128, 1 - 1 / 128, -1.0, 379 * 100 / 1024],
        rtol=1e-12,
    )
    np.testing.assert_allclose(ad.lsb, [1 / 128] * 3 + [100 / 1024])


def test_steady_start_avoids_the_slow_temperature_transient():
    ad = ADSampler(params=triad_ad_params())
    ctx = ad.CreateDefaultContext()
    v = np.array([0.5, -0.25, 9.80665, 25.0])
    ad.analog_input.FixValue(ctx, v)
    ad.set_steady_input(ctx, v)
    Simulator(ad, ctx).AdvanceTo(0.1)
    np.testing.assert_allclose(ad.filtered_output.Eval(ctx), v, rtol=1e-12)
    assert np.all(np.abs(ad.sampled_output.Eval(ctx) - v) <= 0.5 * ad.lsb + 1e-12)


def _amplitude(t, y, f):
    A = np.column_stack([np.sin(2 * math.pi * f * t), np.cos(2 * math.pi * f * t), np.ones_like(t)])
    c = np.linalg.lstsq(A, y, rcond=None)[0]
    return math.hypot(c[0], c[1])


@pytest.mark.parametrize("fc, fs", [(250.0, 500.0), (1.0, 500.0), (20.0, 500.0)])
def test_minus_3db_at_the_configured_corner(fc, fs):
    params = ADSamplerParams(
        channels=[_one(fc, -2.0, 2.0, 24), _one(fc, -2.0, 2.0, 24)],
        sample_period=1 / fs,
        filter_period=1e-3,
    )
    builder = DiagramBuilder()
    # Channel 0 at the corner, channel 1 at a tenth of it (gain ~0.995).
    sine = builder.AddSystem(
        Sine(np.ones(2), 2 * math.pi * np.array([fc, fc / 10]), np.array([0.3, 0.3]))
    )
    ad = builder.AddSystem(ADSampler(params=params))
    builder.Connect(sine.get_output_port(0), ad.analog_input)
    lf = LogVectorOutput(ad.filtered_output, builder, publish_period=1e-3)
    diagram = builder.Build()
    sim = Simulator(diagram)
    t_end = 12.0 / fc + 30.0 / fc  # transient (tau = 1/(2 pi fc)) then whole periods
    sim.AdvanceTo(t_end)
    L = lf.FindLog(sim.get_context())
    t, y = L.sample_times(), L.data()
    keep = t > 12.0 / fc
    # Through the filter: 1/sqrt(2) at the corner.
    assert _amplitude(t[keep], y[0, keep], fc) == pytest.approx(1 / math.sqrt(2), rel=1e-3)
    # A decade below: the first-order value 1/sqrt(1.01) (frequency warping
    # of the bilinear map is negligible there).
    assert _amplitude(t[keep], y[1, keep], fc / 10) == pytest.approx(1 / math.sqrt(1.01), rel=2e-3)


def test_converter_samples_at_the_configured_rate():
    params = ADSamplerParams(
        channels=[_one(250.0, -10.0, 10.0, 16)], sample_period=0.004, filter_period=0.001
    )
    ramp = PiecewisePolynomial.FirstOrderHold([0.0, 1.0], np.array([[0.0, 1.0]]))
    builder = DiagramBuilder()
    src = builder.AddSystem(TrajectorySource(ramp))
    ad = builder.AddSystem(ADSampler(params=params))
    builder.Connect(src.get_output_port(), ad.analog_input)
    log = LogVectorOutput(ad.codes_output, builder, publish_period=0.001)
    diagram = builder.Build()
    sim = Simulator(diagram)
    sim.AdvanceTo(0.1)
    c = log.FindLog(sim.get_context()).data()[0]
    changes = np.flatnonzero(np.diff(c)) + 1  # log indices (ms) of new codes
    assert changes.size > 10
    assert np.all(changes % 4 == 1)  # seen 1 ms after each 4 ms sample


def test_rejects_bad_configuration():
    with pytest.raises(ValueError):
        ADSampler(params=ADSamplerParams(channels=[_one(600.0)]))  # above Nyquist
    with pytest.raises(ValueError):
        ADSampler(params=ADSamplerParams(channels=[_one(10.0)], sample_period=0.0025))
    with pytest.raises(ValueError):
        ADSampler(params=ADSamplerParams(channels=[_one(10.0, 1.0, -1.0)]))


def test_params_round_trip_through_yaml():
    from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed

    p = triad_ad_params(accel_range=30.0, accel_bits=18)
    assert yaml_load_typed(schema=ADSamplerParams, data=yaml_dump_typed(p)) == p
    assert [c.name for c in p.channels] == ["ax", "ay", "az", "temperature"]
    assert p.channels[0].cutoff_hz == 250.0 and p.channels[3].cutoff_hz == 1.0


def test_quantized_held_samples_are_the_converter_outputs_bit_for_bit():
    # A signal sweeping past both ends of the range, on every channel.
    params = triad_ad_params()
    ad_builder = DiagramBuilder()
    t = np.linspace(0.0, 1.0, 11)
    values = np.vstack([60.0 * np.sin(7.3 * t), -55.0 * np.cos(5.1 * t), 3.0 * t, 110.0 * t - 25.0])
    src = ad_builder.AddSystem(TrajectorySource(PiecewisePolynomial.FirstOrderHold(t, values)))
    ad = ad_builder.AddSystem(ADSampler(params=params))
    ad_builder.Connect(src.get_output_port(), ad.analog_input)
    logs = [
        LogVectorOutput(port, ad_builder, publish_period=params.sample_period)
        for port in (ad.held_output, ad.codes_output, ad.sampled_output)
    ]
    diagram = ad_builder.Build()
    sim = Simulator(diagram)
    sim.AdvanceTo(1.0)
    held, codes, sampled = (log.FindLog(sim.get_context()).data().T for log in logs)
    got_codes, got_sampled = ad.quantize(held)
    assert np.any(codes == 0) and np.any(codes == 2**16 - 1)  # both ends clip
    np.testing.assert_array_equal(got_codes, codes)
    np.testing.assert_array_equal(got_sampled, sampled)
