"""The hip mapping's bounds and the mapping.yaml loader: every bad value or layout is an error
naming the file, the key and the valid values."""

from dataclasses import asdict

import numpy as np
import pytest

from cpg_env.core.gaits import LEGS, resolve_gait
from cpg_env.core.mapping import MAPPING_FILE, HipMapping, interpolate_mappings, load_mapping_table
from cpg_env.core.robot import HIP_RANGE_RAD

ENTRY = "{front: {offset_rad: 0.1, scale_rad: 0.5}, hind: {offset_rad: -0.2, scale_rad: 0.8}}"


def mapping_file(tmp_path, text):
    path = tmp_path / "mapping.yaml"
    path.write_text(text)
    return path


# --- HipMapping ------------------------------------------------------------------------------


def test_a_steering_trim_beyond_half_the_hip_range_is_refused_naming_the_range():
    with pytest.raises(
        ValueError,
        match=r"left_right_offset_rad must lie in \[-1\.5708, 1\.5708\] rad \(half the hip range HIP_RANGE_RAD.*got 10",
    ):
        HipMapping(left_right_offset_rad=10)


def test_the_steering_trim_may_reach_half_the_hip_range():
    assert HipMapping(left_right_offset_rad=HIP_RANGE_RAD[1]).left_right_offset_rad == HIP_RANGE_RAD[1]


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("diagonal_offset_rad", -2.0, r"diagonal_offset_rad must lie in \[-1\.5708, 1\.5708\] rad"),
        ("front_offset_rad", 1.6, r"front_offset_rad must lie in \[-1\.5708, 1\.5708\] rad \(the hip range"),
        ("hind_offset_rad", -1e6, r"hind_offset_rad must lie in \[-1\.5708, 1\.5708\] rad"),
        ("front_scale_rad", 1e6, r"front_scale_rad must lie in \[0\.0000, 1\.5708\] rad \(0 stands"),
        ("hind_scale_rad", -0.1, r"hind_scale_rad must lie in \[0\.0000, 1\.5708\] rad"),
        ("front_offset_rad", True, r"front_offset_rad must be a finite number, got True"),
        ("hind_delay_cycles", "0.1", r"hind_delay_cycles must be a finite number, got '0.1'"),
    ],
)
def test_every_offset_and_scale_out_of_the_hip_range_is_refused(field, value, message):
    with pytest.raises(ValueError, match=message):
        HipMapping(**{field: value})


def test_numpy_and_int_values_are_stored_as_plain_floats():
    mapping = HipMapping(front_offset_rad=np.float32(0.25), hind_scale_rad=1)
    assert type(mapping.front_offset_rad) is float and mapping.front_offset_rad == 0.25
    assert type(mapping.hind_scale_rad) is float and mapping.hind_scale_rad == 1.0


@pytest.mark.parametrize(
    ("offsets", "message"),
    [
        ([0.0, 0.0, 0.0, 0.0], r"offsets_rad must be a mapping of \['LF', 'LH', 'RH', 'RF'\]"),
        (dict.fromkeys(LEGS, "a"), r"offsets_rad\['LF'\] must be a number, got str 'a'"),
        (dict.fromkeys(LEGS, True), r"offsets_rad\['LF'\] must be a number, got bool True"),
    ],
)
def test_from_legs_refuses_what_is_not_four_numbers(offsets, message):
    with pytest.raises(ValueError, match=message):
        HipMapping.from_legs(offsets, dict.fromkeys(LEGS, 0.5))


@pytest.mark.parametrize(
    ("entry", "message"),
    [
        (None, r"a mapping entry must be a mapping with front and hind"),
        (
            {"hind": {"offset_rad": 0, "scale_rad": 0.5}},
            r"mapping entry needs front: \{offset_rad, scale_rad\}",
        ),
        (
            {"front": None, "hind": {"offset_rad": 0, "scale_rad": 0.5}},
            r"mapping entry needs front: .*got an empty front",
        ),
        (
            {"front": {"offset_rad": 0}, "hind": {"offset_rad": 0, "scale_rad": 0.5}},
            r"mapping entry's front needs \['scale_rad'\]",
        ),
        (
            {
                "front": {"offset_rad": 0, "scale_rad": 0.5, "scale": 1},
                "hind": {"offset_rad": 0, "scale_rad": 0.5},
            },
            r"front has unknown keys \['scale'\]; valid keys are \['offset_rad', 'scale_rad'\]",
        ),
        (
            {"front": {"offset_rad": "abc", "scale_rad": 0.5}, "hind": {"offset_rad": 0, "scale_rad": 0.5}},
            r"mapping entry's front\.offset_rad must be a number, got str 'abc'",
        ),
        (
            {**HipMapping().to_config(), "left_right": {"offset_rad": "abc"}},
            r"mapping entry's left_right\.offset_rad must be a number, got str 'abc'",
        ),
    ],
)
def test_a_bad_config_entry_names_the_key(entry, message):
    with pytest.raises(ValueError, match=message):
        HipMapping.from_config(entry)


# --- mapping.yaml ------------------------------------------------------------------------------


def test_the_shipped_mapping_file_loads():
    table = load_mapping_table(MAPPING_FILE)
    assert table.for_gait("trot").frequency_hz == pytest.approx(1.8231)


def test_a_mapping_file_without_a_shared_set_names_the_file_and_the_key(tmp_path):
    path = mapping_file(tmp_path, f"gaits:\n  trot: {ENTRY}\n")
    with pytest.raises(ValueError, match=r"mapping file .*mapping\.yaml has no shared set"):
        load_mapping_table(path)


@pytest.mark.parametrize("text", ["", "# nothing here\n", "- 1\n- 2\n"])
def test_an_empty_or_non_mapping_file_names_the_file(tmp_path, text):
    with pytest.raises(
        ValueError, match=r"mapping file .*mapping\.yaml must be a mapping, got .*it needs shared:"
    ):
        load_mapping_table(mapping_file(tmp_path, text))


def test_an_empty_gait_entry_names_the_file_and_the_gait(tmp_path):
    path = mapping_file(tmp_path, f"shared: {ENTRY}\ngaits:\n  trot:\n")
    with pytest.raises(
        ValueError, match=r"mapping file .*mapping\.yaml: gaits\.trot: a mapping entry must be a mapping"
    ):
        load_mapping_table(path)


def test_a_non_numeric_value_names_the_file_and_the_key(tmp_path):
    path = mapping_file(
        tmp_path, "shared: {front: {offset_rad: x, scale_rad: 0.5}, hind: {offset_rad: 0, scale_rad: 0.5}}\n"
    )
    with pytest.raises(
        ValueError,
        match=r"mapping file .*mapping\.yaml: shared: mapping entry's front\.offset_rad must be a number, got str 'x'",
    ):
        load_mapping_table(path)


def test_a_string_trim_names_the_file_the_gait_and_the_key(tmp_path):
    trimmed = ENTRY[:-1] + ", left_right: {offset_rad: '0.1'}}"
    path = mapping_file(tmp_path, f"shared: {ENTRY}\ngaits:\n  canter: {trimmed}\n")
    with pytest.raises(
        ValueError,
        match=r"mapping\.yaml: gaits\.canter: mapping entry's left_right\.offset_rad must be a number, got str '0\.1'",
    ):
        load_mapping_table(path)


def test_an_entry_for_an_unknown_gait_is_refused_naming_the_valid_gaits(tmp_path):
    path = mapping_file(tmp_path, f"shared: {ENTRY}\ngaits:\n  trott: {ENTRY}\n")
    with pytest.raises(
        ValueError, match=r"mapping\.yaml: gaits\.trott: unknown gait 'trott'; valid gaits are \[.*'trot'"
    ):
        load_mapping_table(path)


def test_an_unknown_top_level_key_is_refused(tmp_path):
    path = mapping_file(tmp_path, f"shared: {ENTRY}\ngait:\n  trot: {ENTRY}\n")
    with pytest.raises(
        ValueError, match=r"unknown top-level keys \['gait'\]; valid keys are \['shared', 'gaits'\]"
    ):
        load_mapping_table(path)


@pytest.mark.parametrize(
    ("frequency", "message"),
    [
        (
            "-1.0",
            r"frequency_hz must be a positive finite number, got -1\.0; valid frequencies are \(0, 10\] Hz",
        ),
        ("1e6", r"frequency_hz must be at most 10 Hz, got 1000000\.0"),
        ("fast", r"frequency_hz must be a positive finite number, got str 'fast'"),
    ],
)
def test_a_frequency_out_of_range_in_the_file_names_the_file_and_the_gait(tmp_path, frequency, message):
    entry = ENTRY[:-1] + f", frequency_hz: {frequency}}}"
    path = mapping_file(tmp_path, f"shared: {ENTRY}\ngaits:\n  pace: {entry}\n")
    with pytest.raises(ValueError, match=r"mapping\.yaml: gaits\.pace: " + message):
        load_mapping_table(path)


def test_a_huge_scale_in_the_file_names_the_file_and_the_range(tmp_path):
    path = mapping_file(
        tmp_path,
        "shared: {front: {offset_rad: 0.1, scale_rad: 1.0e6}, hind: {offset_rad: 0, scale_rad: 0.5}}\n",
    )
    with pytest.raises(
        ValueError,
        match=r"mapping\.yaml: shared: HipMapping\.front_scale_rad must lie in \[0\.0000, 1\.5708\] rad",
    ):
        load_mapping_table(path)


def test_a_nan_delay_in_the_file_is_refused(tmp_path):
    entry = "{front: {offset_rad: 0.1, scale_rad: 0.5}, hind: {offset_rad: 0, scale_rad: 0.5, delay_cycles: .nan}}"
    with pytest.raises(
        ValueError, match=r"shared: HipMapping\.hind_delay_cycles must be a finite number, got nan"
    ):
        load_mapping_table(mapping_file(tmp_path, f"shared: {entry}\n"))


def test_residual_offsets_and_scales_match_a_hand_computation():
    mapping = HipMapping(front_offset_rad=0.1, front_scale_rad=0.5, hind_offset_rad=-0.2, hind_scale_rad=0.8)
    action = [1.0, -0.5, 0.0, 0.25, -1.0, 0.5, 0.0, 1.0]
    offsets, scales = mapping.with_residual(action, max_offset_rad=0.2, max_scale_frac=0.4)
    # LEGS order LF, LH, RH, RF: front, hind, hind, front
    assert offsets.tolist() == pytest.approx([0.1 + 0.2, -0.2 - 0.1, -0.2, 0.1 + 0.05])
    assert scales.tolist() == pytest.approx([0.5 * 0.6, 0.8 * 1.2, 0.8, 0.5 * 1.4])


def test_a_zero_residual_is_the_mapping_itself():
    mapping = HipMapping(left_right_offset_rad=0.03, diagonal_scale_frac=0.1)
    offsets, scales = mapping.with_residual(np.zeros(8), 0.2, 0.4)
    assert np.array_equal(offsets, mapping.offsets()) and np.array_equal(scales, mapping.scales())


def test_a_residual_of_the_wrong_shape_is_refused():
    with pytest.raises(ValueError, match=r"shape \(8,\).*got \(4,\)"):
        HipMapping().with_residual(np.zeros(4), 0.2, 0.4)


def test_a_gait_runs_with_its_tuned_set_unless_given_one():
    table = load_mapping_table()
    trot = resolve_gait("trot")
    mapping, frequency = table.settings_for(trot)
    assert mapping == table.for_gait("trot").mapping and frequency == table.for_gait("trot").frequency_hz
    given = HipMapping(front_scale_rad=0.3)
    assert table.settings_for(trot, given, 2.0) == (given, 2.0)
    # an unnamed table, even one with a gait's phases, gets the shared set
    custom = resolve_gait(trot.as_dict())
    assert table.settings_for(custom)[0] == table.shared.mapping
    with pytest.raises(ValueError, match=r"frequency_hz must be at most 10 Hz, got 11"):
        table.settings_for(trot, None, 11.0)


def test_commanded_gait_keeps_its_name_and_min_duty():
    walk = resolve_gait("walk_lateral")
    commanded = HipMapping(hind_delay_cycles=0.1).commanded(walk)
    assert commanded.phases != walk.phases
    assert (commanded.name, commanded.min_duty, commanded.named) == ("walk_lateral", 0.5, True)


def test_a_named_gait_carries_its_min_duty_and_a_table_does_not():
    assert (resolve_gait("walk_diagonal").min_duty, resolve_gait("walk_diagonal").named) == (0.5, True)
    assert (resolve_gait("trot").min_duty, resolve_gait("trot").named) == (0.0, True)
    table = resolve_gait(resolve_gait("walk_diagonal").as_dict())
    assert (table.name, table.min_duty, table.named) == ("custom", 0.0, False)


# --- interpolate_mappings --------------------------------------------------------------------


def test_interpolate_mappings_moves_every_field_on_a_straight_line():
    start = HipMapping(0.1, 0.5, -0.2, 0.8, 0.0)
    end = HipMapping(0.3, 0.3, 0.2, 0.4, -0.2, left_right_offset_rad=0.1, diagonal_scale_frac=0.2)
    quarter = interpolate_mappings(start, end, 0.25)
    # by hand: 0.75 of start's field plus 0.25 of end's
    by_hand = {
        "front_offset_rad": 0.15,
        "front_scale_rad": 0.45,
        "hind_offset_rad": -0.1,
        "hind_scale_rad": 0.7,
        "hind_delay_cycles": -0.05,
        "left_right_offset_rad": 0.025,
        "left_right_scale_frac": 0.0,
        "diagonal_offset_rad": 0.0,
        "diagonal_scale_frac": 0.05,
    }
    assert asdict(quarter) == pytest.approx(by_hand, abs=1e-15)
    # the offsets are linear in the fields: every leg's offset is on its straight line too
    np.testing.assert_allclose(quarter.offsets(), 0.75 * start.offsets() + 0.25 * end.offsets(), atol=1e-15)
    # LF's scale is the pair's times (1 + diagonal): 0.45 * 1.05
    assert quarter.scales()[LEGS.index("LF")] == pytest.approx(0.45 * 1.05, abs=1e-15)
    assert interpolate_mappings(start, end, 0.0) is start and interpolate_mappings(start, end, 1) is end


def test_interpolating_two_sets_without_scale_trims_moves_the_scales_on_straight_lines():
    table = load_mapping_table()
    trot, pace = table.for_gait("trot").mapping, table.for_gait("pace").mapping
    halfway = interpolate_mappings(trot, pace, 0.5)
    np.testing.assert_allclose(halfway.offsets(), (trot.offsets() + pace.offsets()) / 2, atol=1e-15)
    np.testing.assert_allclose(halfway.scales(), (trot.scales() + pace.scales()) / 2, atol=1e-15)
    assert halfway.hind_delay_cycles == pytest.approx((-0.2427 - 0.0604) / 2, abs=1e-15)


def test_interpolating_between_two_sets_at_a_bound_stays_within_it():
    edge = HipMapping(front_offset_rad=HIP_RANGE_RAD[1], front_scale_rad=HIP_RANGE_RAD[1])
    for fraction in np.linspace(0.0, 1.0, 101):
        assert interpolate_mappings(edge, edge, fraction).front_offset_rad == HIP_RANGE_RAD[1]


@pytest.mark.parametrize(
    ("fraction", "message"),
    [
        (1.5, r"fraction must lie in \[0, 1\], got 1\.5"),
        (-0.1, r"fraction must lie in \[0, 1\], got -0\.1"),
        (float("nan"), r"fraction must lie in \[0, 1\], got nan"),
        ("half", r"fraction must be a number in \[0, 1\], got str 'half'"),
    ],
)
def test_a_bad_interpolation_fraction_is_refused_naming_it(fraction, message):
    with pytest.raises(ValueError, match=message):
        interpolate_mappings(HipMapping(), HipMapping(), fraction)


def test_interpolating_what_is_not_a_mapping_is_refused_naming_the_type():
    with pytest.raises(ValueError, match="needs two HipMappings, got HipMapping and dict"):
        interpolate_mappings(HipMapping(), {"front_offset_rad": 0.1}, 0.5)
