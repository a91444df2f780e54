"""Mapping tuning: the objective's constraint, tuning beats a bad start, runs repeat, validation
counts, YAML round-trips, the script writes its outputs."""

import math
import re
import shlex
from dataclasses import dataclass, field, replace

import numpy as np
import pytest

from cpg_env.core.gaits import resolve_gait
from cpg_env.core.mapping import DEFAULT_FREQUENCY_HZ, MAPPING_FILE, HipMapping, TunedGait, load_mapping
from cpg_env.lab.baselines import ZeroResidual
from cpg_env.lab.benchmark import gait_kept
from cpg_env.lab.evaluation import evaluate
from cpg_env.lab.metrics import LEGS, FootfallFidelity
from cpg_env.tuning.objective import INFEASIBLE_SCORE, EpisodeScore, Objective, footfall_violation
from cpg_env.tuning.search_space import SearchSpace
from cpg_env.tuning.tuned_mappings import entry_for, write_mapping_yaml
from cpg_env.tuning.tuner import TuningConfig, Validation, tune, validate

STANDING_STILL = HipMapping(
    front_offset_rad=0.0, front_scale_rad=0.0, hind_offset_rad=0.0, hind_scale_rad=0.0
)
"""A known-bad start: zero scales, so the legs never move and the robot goes nowhere."""


def tiny_objective(**overrides) -> Objective:
    settings = {"space": SearchSpace(), "gaits": ("trot",), "seeds": (0, 1), "episode_s": 2.0} | overrides
    return Objective(**settings)


def test_tuning_improves_on_a_mapping_that_stands_still():
    result = tune(tiny_objective(), budget=20, seed=0, start=STANDING_STILL)
    assert result.n_evaluations == 20
    start_speeds = [e.speed_m_s for e in tiny_objective().episodes(SearchSpace().encode(STANDING_STILL))]
    assert max(abs(v) for v in start_speeds) < 0.02
    assert result.objective > result.start_objective + 0.1
    assert min(result.speeds_m_s["trot"]) > 0.05
    assert result.best_so_far[-1] == pytest.approx(result.objective)
    assert np.all(np.diff(result.best_so_far) >= 0)


def test_same_seed_same_result_and_pool_matches_serial():
    objective = tiny_objective(seeds=(0,), episode_s=1.0)
    space = SearchSpace(tune_frequency=True)
    objective = replace(objective, space=space)
    first = tune(objective, budget=10, seed=3)
    again = tune(objective, budget=10, seed=3)
    pooled = tune(objective, budget=10, seed=3, workers=2)
    other = tune(objective, budget=10, seed=4)
    assert first == again == pooled
    assert other.best_so_far != first.best_so_far


def test_restarts_share_the_budget_and_keep_the_best():
    objective = tiny_objective(seeds=(0,), episode_s=1.0)
    single = tune(objective, budget=10, seed=5)
    double = tune(objective, budget=20, seed=5, restarts=2)
    assert double.n_evaluations == 20 and double.restarts == 2
    # the first restart is the single search, evaluation for evaluation
    assert double.best_so_far[:10] == single.best_so_far
    assert double.objective >= single.objective


def test_tuned_values_are_rounded_to_what_the_yaml_holds():
    result = tune(replace(tiny_objective(episode_s=1.0), space=SearchSpace(tune_frequency=True)), budget=5)
    for value in (*vars(result.mapping).values(), result.frequency_hz):
        assert value == round(value, 4)
    assert result.objective == pytest.approx(np.mean([e.score for e in result.episodes]))


def test_the_search_starts_from_the_spaces_steering_trim():
    steered = SearchSpace(tune_left_right=True, fixed_left_right_rad=-0.1)
    # one evaluation: the start point itself, GhostDog's mapping with the space's trim
    result = tune(replace(tiny_objective(episode_s=1.0), space=steered), budget=1)
    assert result.mapping.left_right_offset_rad == -0.1
    # the command line's five --start numbers take the trim from --left-right-rad
    config = TuningConfig(gaits=("trot",), start=(0.1, 0.5, -0.2, 0.4, -0.2), space=steered)
    assert config.start_mapping == HipMapping(0.1, 0.5, -0.2, 0.4, -0.2, left_right_offset_rad=-0.1)
    with pytest.raises(ValueError, match="hind_delay_cycles"):
        TuningConfig(gaits=("trot",), start=(0.1, 0.5, -0.2, 0.4, 0.7))


def test_a_fall_is_infeasible():
    # hind feet thrown far back at 1.73 Hz tip the trotting robot over within about a second
    tipping = HipMapping(
        front_offset_rad=-0.57, front_scale_rad=0.67, hind_offset_rad=-0.45, hind_scale_rad=0.65
    )
    objective = replace(tiny_objective(episode_s=4.0), space=SearchSpace(tune_frequency=True))
    episodes = objective.episodes(objective.space.encode(tipping, 1.73))
    assert all(e.fell for e in episodes)
    for e in episodes:
        assert not e.feasible and e.violation >= 1.0
        assert e.score == pytest.approx(INFEASIBLE_SCORE - e.violation)
        assert e.duration_s < 2.0


def fidelity_row(**changes: float) -> dict[str, float]:
    """A scored episode that is exactly entrained on a trot, with ``changes`` applied."""
    row = dict.fromkeys(FootfallFidelity.row_keys(), 0.0) | {"fell": 0.0, "entrained": 1.0}
    for leg, lag in zip(LEGS, (0.0, 0.5, 0.0, 0.5), strict=True):
        row |= {
            f"touchdowns_per_cycle_{leg}": 1.0,
            f"locking_{leg}": 1.0,
            f"clean_cycles_{leg}": 1.0,
            f"duty_{leg}": 0.6,
            f"lag_{leg}": lag,
        }
    return row | changes


def test_an_entrained_episode_violates_nothing_and_each_bound_counts_by_its_miss():
    assert footfall_violation(fidelity_row()) == 0.0
    # exactly on each bound is still feasible: the constraint is the entrained verdict itself
    edge = fidelity_row(touchdowns_per_cycle_LH=1.1, locking_RH=0.9, clean_cycles_RF=0.8, lag_error_LH=-0.1)
    assert footfall_violation(edge) == pytest.approx(0.0, abs=1e-12)
    assert footfall_violation(fidelity_row(touchdowns_per_cycle_LH=2.0)) == pytest.approx(0.9)
    assert footfall_violation(fidelity_row(locking_RH=0.5)) == pytest.approx(0.4)
    assert footfall_violation(fidelity_row(clean_cycles_RF=0.3)) == pytest.approx(0.5)
    assert footfall_violation(fidelity_row(lag_error_LH=0.25)) == pytest.approx(0.15)
    assert footfall_violation(fidelity_row(fell=1.0)) == pytest.approx(1.0)


def test_a_hind_double_step_costs_more_than_a_small_lag_error():
    double_step = fidelity_row(
        touchdowns_per_cycle_LH=2.0, touchdowns_per_cycle_RH=2.0, locking_LH=0.05, locking_RH=0.05,
        clean_cycles_LH=0.0, clean_cycles_RH=0.0,
    )  # fmt: skip
    assert footfall_violation(double_step) > footfall_violation(fidelity_row(lag_error_LH=0.15)) > 0.0


def test_a_leg_that_never_lands_is_charged_the_worst_lag_error():
    never = fidelity_row(
        touchdowns_per_cycle_RH=0.0,
        locking_RH=0.0,
        clean_cycles_RH=0.0,
        lag_RH=math.nan,
        lag_error_RH=math.nan,
    )
    assert footfall_violation(never) == pytest.approx(0.9 + 0.9 + 0.8 + 0.5)


def test_walks_are_held_to_their_min_duty():
    short_stance = fidelity_row(duty_LF=0.3)
    assert footfall_violation(short_stance) == 0.0
    assert footfall_violation(short_stance, min_duty=0.65) == pytest.approx(0.35 + 0.05 * 3)


def test_the_tuners_score_and_evaluate_agree_on_the_same_episode():
    mapping = HipMapping(0.1, 0.45, 0.5, 0.2, -0.2)
    objective = tiny_objective(episode_s=3.0)
    mine = objective.score_row("trot", mapping, 1.5, 7)
    kwargs = {"gait": "trot", "frequency_hz": 1.5, "mapping": mapping, "time_limit_s": 3.0}
    (theirs,) = evaluate(ZeroResidual(name="cpg_tuned"), kwargs, 1, [7], warmup_s=objective.warmup_s).rows
    for key, value in mine.items():
        np.testing.assert_equal(theirs[key], value, err_msg=key)
    episode = objective.run_episode("trot", mapping, 1.5, 7)
    assert episode.speed_m_s == theirs["mean_speed_m_s"]
    assert episode.entrained == bool(theirs["entrained"])


@pytest.mark.parametrize(
    "call",
    [
        lambda: tiny_objective(gaits=("gallop",)),
        lambda: validate("gallop", HipMapping(), 1.0, seeds=(1000,), episode_s=1.0),
        lambda: TuningConfig(gaits=("trot", "gallop")),
    ],
)
def test_unknown_gait_raises_naming_it(call):
    with pytest.raises(ValueError, match="'gallop'"):
        call()


def test_bad_settings_raise_naming_the_value():
    with pytest.raises(ValueError, match="'annealing'"):
        tune(tiny_objective(), budget=5, method="annealing")
    with pytest.raises(ValueError, match=r"budget.*got 0"):
        tune(tiny_objective(), budget=0)
    with pytest.raises(ValueError, match=r"restarts.*got 0"):
        tune(tiny_objective(), budget=5, restarts=0)
    with pytest.raises(ValueError, match="episode_s"):
        tiny_objective(episode_s=0.0)
    with pytest.raises(ValueError, match="overlap"):
        TuningConfig(gaits=("trot",), validation_seeds=(0, 1000))
    with pytest.raises(ValueError, match=r"sigma0 must lie in \(0, 1\].*got 0\.0"):
        TuningConfig(gaits=("trot",), sigma0=0.0)
    with pytest.raises(ValueError, match=r"sigma0 must lie in \(0, 1\].*got -0\.1"):
        tune(tiny_objective(), budget=5, sigma0=-0.1)


@dataclass(frozen=True)
class RecordingObjective(Objective):
    """Scores every candidate 0 without an episode, and keeps the points it was asked about."""

    seen: list = field(default_factory=list)

    def episodes(self, unit):
        self.seen.append(np.asarray(unit, dtype=float))
        return [EpisodeScore("trot", 0, 0.0, False, 1.0, True, 0.5, 0.0, 0.0)]


@pytest.mark.parametrize(("sigma0", "near"), [(0.002, True), (None, False)])
def test_cmaes_first_step_is_sigma0_of_the_cube(sigma0, near):
    # a tiny first step keeps every candidate next to the start; the default (0.25) does not
    objective = RecordingObjective(SearchSpace(), ("trot",))
    start = HipMapping(0.1, 0.5, -0.2, 0.4, -0.1)
    tune(objective, budget=16, method="cmaes", start=start, sigma0=sigma0)
    x0 = SearchSpace().encode(start)
    farthest = max(float(np.max(np.abs(x - x0))) for x in objective.seen)
    assert len(objective.seen) > 1 and (farthest < 0.02) is near


def test_a_per_leg_search_starts_from_the_spaces_trims():
    space = SearchSpace(tune_per_leg=True, fixed_left_right_rad=0.01, fixed_per_leg=(-0.1, 0.05, 0.13))
    config = TuningConfig(gaits=("canter",), start=(0.3, 0.9, 0.4, 0.03, -0.08), space=space)
    assert config.start_mapping == HipMapping(0.3, 0.9, 0.4, 0.03, -0.08, 0.01, -0.1, 0.05, 0.13)
    # one evaluation: the start itself, kept whole
    result = tune(replace(tiny_objective(episode_s=1.0), space=space), budget=1, start=config.start_mapping)
    assert result.mapping == config.start_mapping
    with pytest.raises(ValueError, match=r"fixed_per_leg must be three finite numbers.*got \(0\.1, 0\.2\)"):
        SearchSpace(fixed_per_leg=(0.1, 0.2))
    with pytest.raises(ValueError, match=r"left_right_scale_frac must lie in \(-1, 1\)"):
        SearchSpace(fixed_per_leg=(1.2, 0.0, 0.0))


def validation(speeds, fell, entrained, gait="trot", duty=0.6) -> Validation:
    rows = [
        fidelity_row(fell=float(f), **({} if e else {"locking_LH": 0.5, "entrained": 0.0}))
        | {"mean_speed_m_s": v, "cost_of_transport": 1.0}
        | {f"duty_{leg}": duty for leg in LEGS}
        for v, f, e in zip(speeds, fell, entrained, strict=True)
    ]
    n = len(speeds)
    return Validation(gait, HipMapping(), 1.0, tuple(range(1000, 1000 + n)), 20.0, tuple(rows))


def test_acceptance_needs_four_entrained_seeds_and_counts_fast_ones_apart():
    five = [True] * 5
    slow = validation([0.1] * 5, [False] * 5, five)
    assert slow.n_entrained == 5 and slow.n_fast == 0 and slow.accepted
    one_off = validation([0.4] * 5, [False] * 5, [True, True, True, True, False])
    assert one_off.n_entrained == 4 and one_off.accepted and one_off.n_fast == 5
    two_off = validation([0.4] * 5, [False] * 5, [True, True, True, False, False])
    assert not two_off.accepted
    two_falls = validation([0.4] * 5, [False, False, True, True, False], five)
    assert two_falls.n_entrained == 3 and not two_falls.accepted and two_falls.n_fast == 3
    flight_walk = validation([0.4] * 5, [False] * 5, five, gait="walk_lateral", duty=0.45)
    assert flight_walk.n_entrained == 0 and not flight_walk.accepted
    walk = validation([0.4] * 5, [False] * 5, five, gait="walk_lateral", duty=0.55)
    assert walk.accepted
    figures = one_off.figures()
    assert figures["entrained_seeds"] == "4/5" and figures["fast_seeds"] == "5/5"
    assert figures["touchdowns_per_cycle"] == [1.0, 1.0, 1.0, 1.0]
    assert figures["locking"][1] == pytest.approx(0.9)  # four seeds at 1, one at 0.5


def test_validation_uses_the_benchmark_scoring():
    v = validate("trot", HipMapping(), 1.0, seeds=(1000, 1001), episode_s=2.0)
    assert v.seeds == (1000, 1001) and len(v.speeds_m_s) == 2
    assert 0.0 < v.speed_mean_m_s < 0.3
    assert v.figures()["fell"] == "0/2"


def test_load_mapping_sees_an_edited_file_at_once(tmp_path):
    # parses are cached by file text, so an edit (even of the same size, at once) is never stale
    path = tmp_path / "mapping.yaml"
    entry = (
        "shared:\n  front: {offset_rad: 0.1, scale_rad: 0.5}\n  hind: {offset_rad: -0.2, scale_rad: 0.8}\n"
    )
    path.write_text(entry)
    assert load_mapping("trot", path).mapping == HipMapping()
    path.write_text(entry.replace("0.8", "0.7"))
    assert load_mapping("trot", path).mapping == HipMapping(hind_scale_rad=0.7)


def test_yaml_writer_round_trips_through_load_mapping_and_merges(tmp_path):
    objective = replace(tiny_objective(seeds=(0,), episode_s=1.0), space=SearchSpace(tune_frequency=True))
    trot = tune(objective, budget=3, seed=0)
    pace = tune(replace(objective, gaits=("pace",)), budget=3, seed=1)
    path = tmp_path / "mapping.yaml"
    shared = entry_for(replace(trot, gaits=("trot", "pace")), {"note": "test"}, "pytest")
    write_mapping_yaml(path, {"trot": entry_for(trot, {"speed_m_s_mean": 0.1}, "pytest")}, shared)
    write_mapping_yaml(path, {"pace": entry_for(pace, None, "pytest")})  # keeps trot and the shared set

    for gait, result in (("trot", trot), ("pace", pace)):
        loaded = load_mapping(gait, path)
        assert loaded.mapping == result.mapping
        assert loaded.frequency_hz == result.frequency_hz
    assert load_mapping("bound", path).mapping == trot.mapping  # no entry: the shared set
    assert path.read_text().startswith("# CPG output -> hip angle mapping")
    assert "speed_m_s_mean: 0.1" in path.read_text()
    assert not list(tmp_path.glob(".*partial"))


def test_the_yaml_writer_refuses_an_entry_for_an_unknown_gait_and_writes_nothing(tmp_path):
    path = tmp_path / "mapping.yaml"
    with pytest.raises(ValueError, match=r"unknown gait 'trott'; valid gaits are \[.*'trot'"):
        write_mapping_yaml(path, {"trott": HipMapping().to_config()}, HipMapping().to_config())
    assert not path.exists()


def test_load_mapping_sees_a_rewritten_file(tmp_path):
    # the env reads mapping.yaml at every reset through a cache; a tuner's rewrite must show
    path = tmp_path / "mapping.yaml"
    first, second = HipMapping(front_scale_rad=0.4), HipMapping(front_scale_rad=0.6)
    write_mapping_yaml(path, {}, {"front": first.to_config()["front"], "hind": first.to_config()["hind"]})
    assert load_mapping("trot", path).mapping == first
    assert load_mapping("trot", path) == load_mapping("trot", path)
    write_mapping_yaml(path, {"trot": {**second.to_config(), "frequency_hz": 1.7}})
    assert load_mapping("trot", path) == TunedGait(second, 1.7)
    assert load_mapping("pace", path).mapping == first


def test_a_set_without_a_frequency_runs_at_the_default_one():
    assert TunedGait(HipMapping()).frequency_hz_or_default == DEFAULT_FREQUENCY_HZ == 1.0
    assert TunedGait(HipMapping(), 2.5).frequency_hz_or_default == 2.5


def test_the_repo_mapping_file_loads_for_every_gait():
    from cpg_env.core.gaits import gait_names

    for gait in gait_names():
        tuned = load_mapping(gait, MAPPING_FILE)
        assert isinstance(tuned.mapping, HipMapping)


def test_every_command_recorded_in_the_mapping_file_still_parses(load_script, capsys):
    # the flags are generated from the dataclasses: the recorded commands must reproduce
    script = load_script("tune_mapping")
    commands = set(
        re.findall(
            r"command: ((?:python scripts/tune_mapping\.py|cpgquad tune)[^\n]*(?:\n {6,}[^\n:]*)*)",
            MAPPING_FILE.read_text(),
        )
    )
    assert commands
    for command in commands:
        argv = shlex.split(" ".join(command.split()))[2:]
        args = script.parse_args(argv)
        low, high = args.tuning.space.frequency_hz
        assert args.tuning.space.tune_frequency and 0.8 <= low < high <= 3.0
        assert args.tuning.search_seeds >= 3 and args.tuning.episode_s == 20.0
    # the canter's set has every leg's own offset and scale: its command searched them
    (canter,) = [c for c in commands if "--gaits canter" in " ".join(c.split())]
    assert script.parse_args(shlex.split(" ".join(canter.split()))[2:]).tuning.space.tune_per_leg
    assert load_mapping("canter", MAPPING_FILE).mapping.per_leg
    args = script.parse_args(
        ["--gaits", "trot", "--validation-seeds", "2", "--start", "0", "0.5", "-0.1", "0.6", "0.1"]
    )
    assert args.tuning.validation_seeds == (1000, 1001) and args.tuning.start_mapping == HipMapping(
        0, 0.5, -0.1, 0.6, 0.1
    )
    with pytest.raises(SystemExit):
        script.parse_args(["--gaits", "trott"])
    said = " ".join(capsys.readouterr().err.split())
    assert "unknown gait 'trott'" in said and "'walk_lateral'" in said


def test_tune_mapping_script_writes_its_outputs(tmp_path, load_script):
    script = load_script("tune_mapping")
    before = MAPPING_FILE.read_text()
    out, yaml_path = tmp_path / "tuning", tmp_path / "mapping.yaml"
    argv = [
        "--gaits",
        "trot",
        "pace",
        "--budget",
        "4",
        "--seeds",
        "1",
        "--episode-s",
        "1",
        "--tune-frequency",
        "--shared",
        "--shared-budget",
        "3",
        "--shared-seeds",
        "1",
        "--validation-seeds",
        "1",
        "--validation-episode-s",
        "1",
        "--workers",
        "1",
        "--out",
        str(out),
        "--write",
        str(yaml_path),
    ]
    assert script.main(argv) == 0
    for name in ("summary.csv", "summary.md", "convergence.csv", "command.txt"):
        assert (out / name).is_file()
    summary = (out / "summary.csv").read_text().splitlines()
    assert len(summary) == 1 + 2 + 2  # header, trot, pace, shared on trot and on pace
    assert load_mapping("trot", yaml_path).frequency_hz is not None
    assert "--budget 4" in (out / "command.txt").read_text()
    assert MAPPING_FILE.read_text() == before


@pytest.mark.parametrize(
    "changes",
    [{}, {"touchdowns_per_cycle_LH": 2.0}, {"locking_RH": 0.5}, {"fell": 1.0}, {"duty_LF": 0.3}],
)
@pytest.mark.parametrize("gait", ["trot", "walk_lateral"])
def test_the_tuners_constraint_is_the_benchmarks_acceptance_rule(changes, gait):
    row = fidelity_row(**changes)
    row["entrained"] = float(
        all(row[f"touchdowns_per_cycle_{leg}"] == 1.0 and row[f"locking_{leg}"] == 1.0 for leg in LEGS)
    )
    assert (footfall_violation(row, resolve_gait(gait).min_duty) == 0.0) == gait_kept(row, gait)
