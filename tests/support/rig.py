"""Building one test's calibration rig from a shipped scenario, for the rig
tests."""

from triadcal.diagrams.calibration_rig import make_calibration_rig
from triadcal.diagrams.campaign_runner import (
    plan_tests,
    scenario_reference_counts,
    scenario_true_model,
    servo_params_for_campaign,
    start_configuration,
)
from triadcal.diagrams.scenario import load_scenario


def scenario_test_rig(joint, kind, triad_params, options, scenario=None):
    """The rig of ``scenario``'s (default: ``quick``) ``kind`` test of
    ``joint`` (1-based) with ``triad_params`` and ``options``
    (`RigOptions`); returns (rig, model, q_start (rad), spec, scenario)."""
    scenario = scenario or load_scenario("quick")
    model = scenario_true_model(scenario)
    q_start = start_configuration(model, scenario_reference_counts(scenario, model))
    specs = plan_tests(scenario, model, q_start, [joint])
    spec = next(s for s in specs if s.kind == kind)
    servo = servo_params_for_campaign(model, q_start, specs, scenario.plant_time_step_s)
    rig = make_calibration_rig(
        true_model=model,
        servo_params=servo,
        triad_params=triad_params,
        ad_params=scenario.ad,
        joint_sensor_params=scenario.joint_sensors,
        q_start=q_start,
        joint_index=joint - 1,
        motion=spec.motion,
        time_step=scenario.plant_time_step_s,
        options=options,
    )
    return rig, model, q_start, spec, scenario
