"""Property-based tests, hypothesis.

* random scenarios inside the operational envelope (speeds 8-14 m/s, NV offset -15..15 m, NV
  weights on the simplex) never give a collision, a speed below 0 or a violated admissibility
  constraint at the sampling instants (u >= u_min, u <= m v + b);
* the plants always match the discrete model between sampling instants;
* random malformed scenario files always give a clean ValueError (never another exception).

Profiles (registered here, not in conftest.py): the default ``aimpc-short`` runs a few derandomized
examples (< 60 s for the file); ``HYPOTHESIS_PROFILE=long`` runs many random ones.
"""

import dataclasses
import os

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from aimpc_drake.models import DiscreteModels
from aimpc_drake.params import Scenario, load_scenario, scenario_from_dict
from aimpc_drake.simulate import run_closed_loop

from tests.helpers import TEST_BACKEND, assert_ego_admissible, sample_indices

settings.register_profile("aimpc-short", max_examples=8, deadline=None, derandomize=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("long", max_examples=200, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
LONG = os.environ.get("HYPOTHESIS_PROFILE") == "long"
PROFILE = settings.get_profile("long" if LONG else "aimpc-short")
# Cheap properties get more examples in the short profile too.
CHEAP = settings(PROFILE, max_examples=PROFILE.max_examples * (5 if LONG else 25))

BASE = load_scenario("A")
METHODS = ("aimpc", "nonadaptive", "cv", "ca")


@st.composite
def simplex3(draw):
    w = np.array([draw(st.integers(0, 20)) for _ in range(3)], float)
    if w.sum() == 0:
        w[draw(st.integers(0, 2))] = 1.0
    w = w / w.sum()
    w[2] = 1.0 - w[0] - w[1]  # exact sum
    return tuple(float(max(x, 0.0)) for x in w)


envelope = st.fixed_dictionaries({
    "ego_v0_m_s": st.floats(8.0, 14.0),
    "nv_v0_m_s": st.floats(8.0, 14.0),
    "nv_offset_m": st.floats(-15.0, 15.0),
    "q": simplex3(),
    "method": st.sampled_from(METHODS),
})


def _scenario(ex):
    return BASE.replace(initial={"ego_v0_m_s": ex["ego_v0_m_s"], "nv_v0_m_s": ex["nv_v0_m_s"],
                                 "nv_offset_m": ex["nv_offset_m"]},
                        nv_mpc={"q": ex["q"]}, name="property")


def check_envelope_run(sc, run):
    m = run.metrics
    assert not m.collision, f"COLLISION (real finding) in {sc.initial}, q = {sc.nvs[0].q}"
    veh = sc.vehicle
    idx = sample_indices(run)
    assert_ego_admissible(run, veh)
    assert np.all(run.nv[0][idx, 1] >= -1e-6)
    # NV admissibility at the sampling instants: its held command is logged densely; the sample
    # at t_k still shows the command before the update at t_k, so read the next log instant.
    un = run.nv_u[0][np.minimum(np.asarray(idx) + 1, len(run.t) - 1)]
    vn = run.nv[0][idx, 1]
    assert np.all(un >= veh.u_min_m_s2 - 1e-6)
    assert np.all(un <= np.minimum(veh.m1_1_s * vn + veh.b1_m_s2,
                                   veh.m2_1_s * vn + veh.b2_m_s2) + 1e-3)
    # The plants are the exact discrete model from sample to sample (to round-off: the exact
    # plants compose eight flows of a log period per sampling period).
    md = DiscreteModels.build(veh, sc.dt_s)
    for j in range(len(idx) - 1):
        i, i1 = idx[j], idx[j + 1]
        ue = np.asarray(run.steps[j].command)
        np.testing.assert_allclose(run.ego[i1], md.Ad @ run.ego[i] + md.Bd @ ue, rtol=0,
                                   atol=1e-8)
        np.testing.assert_allclose(run.nv[0][i1], md.Ad_nv @ run.nv[0][i] + md.Bd_nv[:, 0] * un[j],
                                   rtol=0, atol=1e-8)
    assert sum(run.status_counts().values()) == len(run.steps)


@PROFILE
@given(ex=envelope)
def test_envelope_never_collides_and_stays_admissible(ex):
    sc = _scenario(ex)
    run = run_closed_loop(sc, ex["method"], backend=TEST_BACKEND, hindrance=False)
    check_envelope_run(sc, run)


# Examples found by hypothesis or chosen by hand at the envelope's corners; any collision here is
# a real finding to report, not to be weakened.
CORNERS = [
    dict(ego_v0_m_s=8.0, nv_v0_m_s=14.0, nv_offset_m=-15.0, q=(0.0, 1.0, 0.0), method="aimpc"),
    dict(ego_v0_m_s=14.0, nv_v0_m_s=8.0, nv_offset_m=15.0, q=(1.0, 0.0, 0.0), method="aimpc"),
    dict(ego_v0_m_s=14.0, nv_v0_m_s=14.0, nv_offset_m=0.0, q=(0.0, 0.0, 1.0), method="cv"),
    dict(ego_v0_m_s=8.0, nv_v0_m_s=8.0, nv_offset_m=2.0, q=(1 / 3, 1 / 3, 1 / 3),
         method="nonadaptive"),
]


@pytest.mark.parametrize("ex", CORNERS, ids=[f"corner{i}" for i in range(len(CORNERS))])
def test_envelope_corners(ex):
    sc = _scenario(ex)
    check_envelope_run(sc, run_closed_loop(sc, ex["method"], backend=TEST_BACKEND,
                                           hindrance=False))


# ------------------------------------------------------------------ malformed scenario files
_FIELDS = {sec: list(type(getattr(BASE, sec)).__dataclass_fields__)
           for sec in ("vehicle", "road", "ego_mpc", "nv_mpc", "estimator", "initial", "sim")}
scalars = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6),
                    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=8))
yamlish = st.recursive(scalars, lambda c: st.one_of(
    st.lists(c, max_size=3), st.dictionaries(st.text(max_size=6), c, max_size=3)), max_leaves=8)


@st.composite
def mutated(draw):
    """A valid scenario dict with one field replaced by an arbitrary YAML value."""
    sec = draw(st.sampled_from(sorted(_FIELDS)))
    key = draw(st.sampled_from(_FIELDS[sec]))
    return {sec: {key: draw(yamlish)}}, f"{sec}.{key}"


def _load_text(tmp_path_factory, text):
    path = tmp_path_factory.mktemp("prop") / "s.yaml"
    path.write_text(text, encoding="utf-8")
    return load_scenario(path)


def _check_valid_or_clean_error(tmp_path_factory, text):
    """A file loads into a Scenario whose dict form loads back to the same Scenario, or fails
    with one non-empty line (any other exception fails the test)."""
    try:
        sc = _load_text(tmp_path_factory, text)
    except ValueError as exc:
        msg = str(exc)
        assert msg and "\n" not in msg, msg
        return
    assert isinstance(sc, Scenario)
    data = dataclasses.asdict(sc)
    del data["faults"]  # its YAML form differs from the dataclass's fields
    assert scenario_from_dict(data).replace(faults=sc.faults) == sc


@CHEAP
@given(case=mutated())
def test_mutated_field_is_valid_or_a_clean_error_naming_it(case):
    data, name = case
    try:
        scenario_from_dict(data)
    except ValueError as exc:
        msg = str(exc)
        assert "\n" not in msg
        # The message names the field (or, for cross-section checks, the field it conflicts with).
        assert name in msg or name.split(".")[0] in msg or "ramp_end_m" in msg \
            or "lane_width_m" in msg or "ellipse_a_m" in msg or "v_ref_m_s" in msg \
            or "v_max_m_s" in msg or "dt_s" in msg, msg


@CHEAP
@given(data=yamlish)
def test_arbitrary_yaml_is_valid_or_a_clean_error(data, tmp_path_factory):
    try:
        text = yaml.safe_dump(data)
    except yaml.YAMLError:
        return
    _check_valid_or_clean_error(tmp_path_factory, text)


@CHEAP
@given(text=st.text(max_size=60))
def test_arbitrary_text_is_valid_or_a_clean_error(text, tmp_path_factory):
    if "\x00" in text or any(0xD800 <= ord(c) <= 0xDFFF for c in text):
        return
    _check_valid_or_clean_error(tmp_path_factory, text)


@CHEAP
@given(q=st.tuples(*[st.floats(-2, 2, allow_nan=False)] * 3))
def test_nv_weights_accepted_iff_on_the_simplex(q):
    on = all(w >= 0 for w in q) and abs(sum(q) - 1) <= 1e-6
    try:
        scenario_from_dict({"nv_mpc": {"q": list(q)}})
        assert on
    except ValueError as exc:
        assert not on and "nv_mpc.q" in str(exc)


@CHEAP
@given(v=st.floats(-50, 80, allow_nan=False))
def test_initial_speed_accepted_iff_in_the_admissible_envelope(v):
    ok = 0 <= v <= BASE.vehicle.v_admissible_max()
    try:
        scenario_from_dict({"initial": {"ego_v0_m_s": v}})
        assert ok
    except ValueError as exc:
        assert not ok and "initial.ego_v0_m_s" in str(exc)
