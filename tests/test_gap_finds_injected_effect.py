"""Proof on withheld effects: a known effect injected in the independent ground truth is hidden from
the diagnosis and recovered; nothing injected, nothing named; head-only data cannot tell."""
import pytest

from posture.gap.selftest import SHARE_TOLERANCE, SNR_MIN, run_case, run_selftest, score
from posture.gap.simulate_vibration import EFFECT_SIZES

BODY_OUTPUTS = {"torso_z", "lower_torso_z", "leg_l_z", "leg_r_z", "apparent_mass"}


@pytest.mark.slow
def test_every_effect_named_and_null_stays_quiet_in_the_closed_family():
    # every candidate at a random size in the 5-DOF family with other parameters, plus a null (7 diagnoses)
    table = run_selftest(seed=1, n=1)
    s = score(table)
    assert set(table["injected"]) == set(EFFECT_SIZES) | {"none"}
    assert s["cases_above_noise"] >= 4
    # the target: named in at least 80 % of the cases above the noise, the null quiet, the share within 0.15
    assert s["named_rate"] >= 0.8 and s["ranked_first_rate"] >= 0.8
    assert s["null_quiet_rate"] == 1.0 and s["false_alarm_rate"] == 0.0
    assert s["share_within_rate"] >= 0.8
    assert s["median_closure"] > 0.2
    assert s["where_rate"] >= 0.5


@pytest.mark.slow
@pytest.mark.parametrize("family", ["br1998", "ws1995"])
def test_a_misspecified_base_with_nothing_injected_names_nothing(family):
    # a 4-DOF body of another family (recalled, unverified parameters: a world generator, not truth):
    # the refitted 5-DOF base misses it by several noise sigmas, and no candidate may take the blame
    null = run_case(None, 7, family=family, n_freq=12)
    assert null["verdict_effect"] == "none" and null["false_alarm"] is False and null["size_of"] == ""
    assert null["explained_share"] == 0.0


@pytest.mark.slow
@pytest.mark.parametrize("seed", [5003, 5034])
def test_a_one_mass_body_with_nothing_injected_is_not_called_a_cushion(seed):
    """Fairley & Griffin's 1-DOF apparent mass (recalled parameters) with nothing injected: the refitted
    5-DOF base misses it, and the cushion candidate closes most of that gap only as a rigid 10 kg mass
    (its stiffness and damping fitted onto their upper bounds). An effect fitted onto a bound is not
    named (posture.gap.verdict._at_bound): before that rule both seeds named 'cushion', 'complete'."""
    null = run_case(None, seed, family="fg1989")
    assert null["verdict_effect"] == "none" and null["false_alarm"] is False
    assert null["leader"] == "cushion" and null["closure"] > 0.5  # it still fits best: only the verdict changed


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 2])
def test_head_alone_absorbs_a_backrest_and_names_the_next_measurement(seed):
    head = run_case("backrest", seed, outputs=("head_z",), n_freq=12)
    assert head["size_of"] == "backrest_hz"  # what the size measures, with its unit
    assert head["snr"] >= SNR_MIN  # the backrest does change the head response...
    assert head["detectable"] < SNR_MIN  # ...but a refitted base model reproduces it within the noise
    assert head["verdict_effect"] == "none" and head["explained_share"] == 0.0
    assert head["identifiable"] is False
    assert head["next_measurement"] in BODY_OUTPUTS


@pytest.mark.slow
def test_head_alone_ranks_a_visceral_mass_first_but_cannot_name_it():
    # with the recalibrated body (legs coupled at the hip) the head response alone leaves a visceral
    # mass and the other effects alike on held-out data: withheld, and a body output named to separate them
    head = run_case("viscera", 0, outputs=("head_z",), n_freq=12)
    assert head["ranked_first"] and head["detectable"] < SNR_MIN
    assert head["verdict_effect"] == "none" and head["identifiable"] is False
    assert head["next_measurement"] in BODY_OUTPUTS


@pytest.mark.slow
def test_too_little_data_names_nothing():
    # head magnitude at 12 frequencies and one magnitude: 12 rows for 13 parameters
    small = run_case(None, 0, outputs=("head_z",), n_freq=12, accel_rms_ms2=(0.5,), phase=False)
    assert small["verdict_effect"] == "none" and small["identifiable"] is False


@pytest.mark.slow
def test_with_torso_lower_torso_and_legs_a_visceral_mass_is_found():
    full = run_case("viscera", 0, outputs=("head_z", "torso_z", "lower_torso_z", "leg_l_z", "leg_r_z"), n_freq=12)
    assert full["detectable"] >= SNR_MIN
    assert full["ranked_first"] and full["named"] and full["identifiable"] is True
    assert full["closure"] > 0.1  # E includes the noise, so closure stays below 1
    # the whole gap is the viscera's: the share it explains is the truth's within 0.15
    assert abs(full["explained_share"] - full["truth_share"]) <= SHARE_TOLERANCE


@pytest.mark.slow
def test_a_backrest_the_refitted_base_absorbs_is_not_named():
    # with the recalibrated body a backrest seen only in the body transmissibilities is absorbed by the
    # refit (less than a noise sigma left): the right answer is no effect, not a guess
    full = run_case("backrest", 0, outputs=("head_z", "torso_z", "lower_torso_z", "leg_l_z", "leg_r_z"), n_freq=12)
    assert full["snr"] >= SNR_MIN and full["detectable"] < SNR_MIN
    assert full["verdict_effect"] == "none" and full["explained_share"] == 0.0


@pytest.mark.slow
@pytest.mark.parametrize("family,seed", [("br1998", 11), ("ws1995", 12), ("fg1989", 11)])
def test_softening_in_a_body_of_another_family_is_named_by_its_trend_across_magnitudes(family, seed):
    """A softening body of another family (3 magnitudes, 3 % noise): the family's own mismatch with the
    5-DOF base is shared by every magnitude and several times the softening's part (truth share 3-5 %),
    so where the softening acts the free discrepancy explains far more than it (28 % on br1998 seed 11)
    and rule 3b did not name it (stop 34). Beside a free discrepancy the same in every magnitude, the
    softening still beats it on the held-out magnitudes, which a magnitude-free gap cannot: rule 3c names
    it, partial, with its small share within 0.15 of the truth."""
    case = run_case("softening", seed, family=family, n_boot=50)
    assert case["detectable"] >= SNR_MIN
    assert case["named"] and case["verdict_effect"] == "softening" and case["confidence"] == "partial"
    assert case["explained_share"] < 0.25 and abs(case["explained_share"] - case["truth_share"]) <= SHARE_TOLERANCE


@pytest.mark.slow
@pytest.mark.parametrize("family,effect", [("br1998", None), ("ws1995", "backrest"), ("chain", None)])
def test_the_trend_rule_names_nothing_that_does_not_change_with_the_magnitude(family, effect):
    """Linear worlds of other families, with nothing or a magnitude-free effect injected: beside the
    condition-free discrepancy the softening gains nothing on the held-out magnitudes (ran: -0.5 to +0.07
    in mean z^2 over 24 such worlds), so rule 3c names no softening."""
    from posture.gap.engine import diagnose  # noqa: F401  (the verdict's keys below are the engine's)

    case = run_case(effect, 11, family=family, n_boot=50)
    assert case["verdict_effect"] != "softening"
