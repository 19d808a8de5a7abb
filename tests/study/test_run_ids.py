"""Run ids: unique and stable by construction; duplicate sweep values are input errors."""

from __future__ import annotations

from pathlib import Path

import pytest

from emato_sumo.errors import InputError
from emato_sumo.kinds import KINDS
from emato_sumo.study import scenario
from emato_sumo.study.run_ids import HASH_SEPARATOR, run_id, scenario_hash, value_label
from emato_sumo.study.studies import load_study


@pytest.mark.parametrize("value, label", [
    ("flat", "flat"), ("EMATO-R", "EMATO-R"), ("rolling_fig", "rolling_fig"), (20, "20"), (20.0, "20.0"), (-5.0, "-5.0"),
    (0.5, "0.5"),
])
def test_plain_values_are_their_own_label(value, label) -> None:
    assert value_label(value) == label


def test_other_values_get_a_readable_prefix_and_a_hash() -> None:
    a, b = value_label("a/prof.csv"), value_label("b/prof.csv")
    assert a.startswith("prof~") and b.startswith("prof~") and a != b
    # Strings YAML reads as something else, odd characters, booleans, mappings: never a plain label.
    labels = [value_label(v) for v in ("20", "true", "null", "a b", "a__b", True, None, {"preset": "holistic", "w_f": 10}, [1, 2])]
    assert all(HASH_SEPARATOR in label for label in labels)
    assert len(set(labels)) == len(labels)
    assert value_label("20") != value_label(20) and value_label(True) != value_label("True")
    # Stable: the label depends on the value alone.
    assert value_label("a/prof.csv") == a and value_label({"w_f": 10, "preset": "holistic"}) == labels[7]


def test_run_ids_join_key_and_label() -> None:
    assert run_id({}) == "single"
    assert run_id({"slope": "flat", "acc.d_min_m": 20, "algorithm": "EMATO-R"}) == "slope-flat__d_min_m-20__algorithm-EMATO-R"


def write(folder: Path, text: str, name: str = "study.yaml") -> Path:
    path = folder / name
    path.write_text(text)
    return path


def profile(folder: Path, slope_rad: float) -> None:
    folder.mkdir()
    (folder / "prof.csv").write_text(f"distance_m,slope_rad\n0,{slope_rad}\n30000,{slope_rad}\n")


def acc(cycle: Path) -> str:
    """A kind-acc scenario's head on the synthetic cycle (no cycle files needed)."""
    return f"kind: acc\ncycle: {cycle}\nwindow: full\nacc: {{initial_gap_m: 40}}\n"


def test_two_profiles_of_the_same_name_get_distinct_stable_ids(tmp_path: Path, wave_cycle: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    profile(tmp_path / "a", 0.0)
    profile(tmp_path / "b", 0.01)
    path = write(tmp_path, acc(wave_cycle) + "sweep:\n  slope: [a/prof.csv, b/prof.csv]\n")
    runs = scenario.load(path).runs
    ids = [run.run_id for run in runs]
    assert len(set(ids)) == 2 and all(i.startswith("slope-prof~") for i in ids)
    # Relative sweep paths resolve against the scenario file, not the working directory.
    assert runs[1].scenario.slope == str(tmp_path / "b" / "prof.csv")
    # The same value keeps its id when the sweep lists other values too; a --set's paths are
    # relative to the current folder, and name the same file with the same id from anywhere.
    profile(tmp_path / "c", 0.02)
    for folder, prefix in ((tmp_path, ""), (tmp_path / "a", "../")):
        monkeypatch.chdir(folder)
        again = scenario.load(path, [f"sweep.slope=[{prefix}c/prof.csv, {prefix}b/prof.csv]"]).runs
        assert again[1].run_id == ids[1] and again[1].scenario.slope == str(tmp_path / "b" / "prof.csv")
        assert again[0].scenario.slope == str(tmp_path / "c" / "prof.csv")


@pytest.mark.parametrize("sweep, fragment", [
    ("slope: [flat, flat]", "sweep.slope: the value 'flat' is listed more than once"),
    ("slope: [a/prof.csv, ./a/prof.csv]", "describe the same scenario"),
    ("acc.d_min_m: [30, 30.0]", "describe the same scenario"),
    ("weights: [holistic, {preset: holistic}]", "describe the same scenario"),
])
def test_duplicate_sweep_values_are_input_errors(tmp_path: Path, wave_cycle: Path, sweep: str, fragment: str) -> None:
    profile(tmp_path / "a", 0.0)
    path = write(tmp_path, acc(wave_cycle) + f"sweep:\n  {sweep}\n")
    with pytest.raises(InputError) as info:
        scenario.load(path)
    assert str(path) in str(info.value) and fragment in str(info.value)


def test_the_scenario_hash_follows_values_and_file_contents_but_not_the_output_folder(tmp_path: Path, wave_cycle: Path) -> None:
    profile(tmp_path / "a", 0.0)
    path = write(tmp_path, acc(wave_cycle) + "slope: a/prof.csv\n")
    base = scenario_hash(scenario.load(path).runs[0].scenario)
    assert scenario_hash(scenario.load(path, ["output.dir=elsewhere"]).runs[0].scenario) == base
    assert scenario_hash(scenario.load(path, ["solver.compiled=false"]).runs[0].scenario) == base
    assert scenario_hash(scenario.load(path, ["solver.compiled=true"]).runs[0].scenario) == base
    assert scenario_hash(scenario.load(path, ["acc.d_min_m=31"]).runs[0].scenario) != base
    (tmp_path / "a" / "prof.csv").write_text("distance_m,slope_rad\n0,0.01\n30000,0.01\n")
    assert scenario_hash(scenario.load(path).runs[0].scenario) != base


def test_the_paper_study_file_lists_every_study_once() -> None:
    files = load_study(Path(__file__).resolve().parents[2] / "scenarios" / "paper_all.yaml")
    sizes = {f.base.name: len(f.runs) for f in files}
    assert sizes == {"png_900m": 3, "ablation_hwfet": 12, "acc_combined": 24, "paper_frenet": 36, "frenet_3lane": 2}
    assert all(run.scenario.output.traffic == (f.base.name == "frenet_3lane") for f in files for run in f.runs)


# This project's improvements (docs/method.md section 7.6): the paper's files set the reference's
# value (kind -> section -> key -> value), but for those in KEPT (section 7.6).
IMPROVEMENTS = {"acc": {"acc": {"opening_decel_mps2": None, "elastic_end": False}}, "png": {"png": {"include_cruise_duration": False}},
                "frenet": {"reference": {"unchecked_retiming": True}}}
KEPT: set[tuple[str, str]] = set()  # (file, key): an improvement a paper file keeps, and why: docs/method.md 7.6


def test_the_paper_files_run_the_papers_method_and_paper_ours_runs_ours() -> None:
    """paper_all.yaml's studies set the reference's value of every improvement (but KEPT);
    paper_ours.yaml runs the same studies (named <name>_ours) with the code's defaults, ours."""
    scenarios = Path(__file__).resolve().parents[2] / "scenarios"
    paper = {f.base.name: f for f in load_study(scenarios / "paper_all.yaml")}
    ours = {f.base.name: f for f in load_study(scenarios / "paper_ours.yaml")}
    assert set(ours) == {f"{name}_ours" for name in ("png_900m", "ablation_hwfet", "acc_combined", "paper_frenet")}
    for name, study in paper.items():
        kind = study.base.kind
        for section, keys in IMPROVEMENTS[kind].items():
            default = KINDS[kind].section() if section == kind else type(getattr(study.base, section))()
            for key, value in keys.items():
                expected = getattr(default, key) if (name, key) in KEPT else value
                assert getattr(getattr(study.base, section), key) == expected, (name, key)
                assert value != getattr(default, key)
                if f"{name}_ours" in ours:
                    assert getattr(getattr(ours[f"{name}_ours"].base, section), key) == getattr(default, key), (name, key)
    for name, study in ours.items():  # the same runs otherwise
        assert len(study.runs) == len(paper[name.removesuffix("_ours")].runs)


@pytest.mark.parametrize("text, key", [
    ("studies: []\n", "studies"),
    ("studies: [a.yaml]\nextra: 1\n", "extra"),
    ("studies: [{file: a.yaml, set: 3}]\n", "studies[0]"),
])
def test_bad_study_files_are_input_errors(tmp_path: Path, text: str, key: str) -> None:
    path = write(tmp_path, text)
    with pytest.raises(InputError) as info:
        load_study(path)
    assert info.value.key == key and str(path) in str(info.value)


def test_two_studies_of_one_name_are_refused(tmp_path: Path) -> None:
    write(tmp_path, "kind: png\nname: same\n", "a.yaml")
    write(tmp_path, "kind: png\nname: same\n", "b.yaml")
    with pytest.raises(InputError, match="two scenario files are named 'same'"):
        load_study(write(tmp_path, "studies: [a.yaml, b.yaml]\n"))
