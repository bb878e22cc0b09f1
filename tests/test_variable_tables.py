"""The variable tables (models/*/variables.toml) and the common tables they include
(models/common/*.toml): every declaration is written once, and an include row is
replaced by the declarations it names, where it stands."""

from __future__ import annotations

import json
import sys
import tomllib
from collections import defaultdict
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "models"

sys.path.insert(0, str(MODELS))  # fmu_build.py is a script, not a package module
import fmu_build  # noqa: E402

# Each quarter car keeps the output its deflection_limit bounds in its own table:
# tests/test_divergence.py edits that bound there.
WRITTEN_IN_EACH_QUARTER_CAR = {"suspension_deflection": {"QuarterCarPassive", "QuarterCarActive",
                                                         "QuarterCarSemiActive"}}


def tables() -> dict[str, dict]:
    """Every table as written (includes unresolved), by file name relative to models/."""
    paths = sorted(MODELS.glob("*/variables.toml")) + sorted((MODELS / "common").glob("*.toml"))
    return {str(p.relative_to(MODELS)): tomllib.loads(p.read_text()) for p in paths}


def test_no_declaration_or_type_is_written_twice():
    places = defaultdict(list)
    for file, data in tables().items():
        for row in data.get("variables", []):
            if "include" not in row:
                places[json.dumps(row, sort_keys=True)].append((file, row["name"]))
        for tname, t in data.get("types", {}).items():
            places["type " + tname + json.dumps(t, sort_keys=True)].append((file, tname))
    repeated = {}
    for where in places.values():
        name = where[0][1]
        allowed = {f"{m}/variables.toml" for m in WRITTEN_IN_EACH_QUARTER_CAR.get(name, ())}
        if len(where) > 1 and {file for file, _ in where} != allowed:
            repeated[name] = [file for file, _ in where]
    assert repeated == {}


def test_every_common_declaration_is_included_by_a_model():
    included = defaultdict(set)
    for data in tables().values():
        for row in data.get("variables", []):
            if "include" in row:
                included[row["from"]].update(row["include"])
    for path in sorted((MODELS / "common").glob("*.toml")):
        declared = {row["name"] for row in tomllib.loads(path.read_text())["variables"]}
        assert declared == included[path.stem], path


def write_tables(tmp_path: Path, model: str, common: dict[str, str]) -> Path:
    """A model folder models/M with the given table, and common tables, under tmp_path."""
    folder = tmp_path / "models" / "M"
    folder.mkdir(parents=True)
    (folder / "variables.toml").write_text('[model]\nname = "M"\n' + model)
    (tmp_path / "models" / "common").mkdir()
    for name, text in common.items():
        (tmp_path / "models" / "common" / f"{name}.toml").write_text(text)
    return folder


def parameter(name: str, vr: int, extra: str = "") -> str:
    return f'[[variables]]\nname = "{name}"\nvr = {vr}\ncausality = "parameter"\nstart = 1\n{extra}\n'


MODE = '[types.Mode]\nitems = [{ name = "on", value = 1 }, { name = "off", value = 2 }]\n\n'
SHARED = MODE + parameter("p", 2) + parameter("mode", 3, 'type = "Mode"') + parameter("q", 4)


def test_an_include_row_is_replaced_where_it_stands_and_the_guid_is_that_of_the_table_written_out(tmp_path):
    folder = write_tables(tmp_path, parameter("first", 1) + '[[variables]]\nfrom = "shared"\ninclude = ["mode", "p"]\n\n'
                          + parameter("last", 5), {"shared": SHARED})
    model = fmu_build.load_model(folder)
    assert [v.name for v in model.variables] == ["first", "mode", "p", "last"]
    assert [v.index for v in model.variables] == [1, 2, 3, 4]
    assert list(model.types) == ["Mode"] and model.variables[1].max == 2
    inline = write_tables(tmp_path / "inline", MODE + parameter("first", 1) + parameter("mode", 3, 'type = "Mode"')
                          + parameter("p", 2) + parameter("last", 5), {})
    assert fmu_build.load_model(inline).guid == model.guid


def refusal(tmp_path: Path, model: str, common: dict[str, str]) -> str:
    folder = write_tables(tmp_path, model, common)
    with pytest.raises(fmu_build.TableError) as info:
        fmu_build.load_model(folder)
    return str(info.value).replace(str(tmp_path / "models"), "models")


def include(source: str, *names: str) -> str:
    return f'[[variables]]\nfrom = "{source}"\ninclude = {json.dumps(list(names))}\n\n'


def test_a_missing_common_table_is_named_with_the_row_that_includes_it(tmp_path):
    assert refusal(tmp_path, parameter("first", 1) + include("nowhere", "p"), {}) == (
        "models/M/variables.toml: variables[1].from = 'nowhere': there is no common table "
        "models/common/nowhere.toml")


def test_a_name_the_common_table_does_not_declare_is_refused(tmp_path):
    assert refusal(tmp_path, include("shared", "p", "r"), {"shared": SHARED}) == (
        "models/M/variables.toml: variables[0].include names 'r', which models/common/shared.toml does not declare")


def test_a_name_declared_by_the_model_and_included_is_declared_twice(tmp_path):
    assert refusal(tmp_path, parameter("p", 1) + include("shared", "p"), {"shared": SHARED}) == (
        "models/M/variables.toml: variable 'p' is declared twice: models/M/variables.toml variables[0] and "
        "models/common/shared.toml variables[0] (included by models/M/variables.toml variables[1])")


def test_a_value_reference_taken_twice_after_inclusion_is_refused(tmp_path):
    assert refusal(tmp_path, parameter("own", 2) + include("shared", "p"), {"shared": SHARED}) == (
        "models/M/variables.toml: variable 'p': vr = 2 is already used by models/M/variables.toml variables[0]")


def test_an_include_cycle_is_refused_naming_the_chain(tmp_path):
    assert refusal(tmp_path, include("a", "x"), {"a": include("b", "y") + parameter("x", 1),
                                                 "b": include("a", "x") + parameter("y", 2)}) == (
        "models/common/b.toml: variables[0].from = 'a' closes an include cycle: a -> b -> a")


def test_an_enumeration_type_declared_by_the_model_and_a_common_table_is_refused(tmp_path):
    assert refusal(tmp_path, MODE + include("shared", "mode"), {"shared": SHARED}) == (
        "models/M/variables.toml: variables[0]: the type 'Mode' of 'mode' is declared in both "
        "models/M/variables.toml and models/common/shared.toml")


def test_an_include_row_holds_only_from_and_include(tmp_path):
    assert refusal(tmp_path, '[[variables]]\nfrom = "shared"\ninclude = ["p"]\nvr = 9\n', {"shared": SHARED}) == (
        "models/M/variables.toml: variables[0]: an include row has exactly the keys 'from' (a table in "
        "models/common) and 'include' (the names to take from it), not ['from', 'include', 'vr']")


# ---------------------------------------------------------------- Model Exchange: states and derivatives

STEP_PARAMETER = parameter("integrator_step", 9, "min = 1e-7")


def test_each_state_becomes_a_variable_with_its_derivative_after_the_declared_ones(tmp_path):
    folder = write_tables(tmp_path, 'states = ["x", "v"]\nevent_indicators = ["crossing"]\n\n'
                          + parameter("k", 1) + STEP_PARAMETER, {})
    model = fmu_build.load_model(folder)
    assert [(v.name, v.vr, v.causality) for v in model.variables[2:]] == [
        ("x", 1000, "local"), ("v", 1001, "local"), ("der(x)", 2000, "local"), ("der(v)", 2001, "local")]
    assert [v.slot for v in model.variables] == [0, 1, 2, 3, 4, 5]  # the declared ones keep their slots
    header = fmu_build.variables_header(model)
    assert "R_state_x = 2" in header and "R_der_v = 5" in header and "Z_crossing = 0" in header
    assert "FMU_STATE_SLOTS[] = {2, 3}" in header and "FMU_DERIVATIVE_SLOTS[] = {4, 5}" in header
    xml = fmu_build.model_description(model).decode()
    assert 'numberOfEventIndicators="1"' in xml and '<ModelExchange modelIdentifier="M"' in xml
    assert 'name="der(x)"' in xml and 'derivative="3"' in xml  # der(x) points at x, the third variable


def test_a_state_named_as_a_declared_variable_is_refused(tmp_path):
    message = refusal(tmp_path, 'states = ["k"]\n\n' + parameter("k", 1) + STEP_PARAMETER, {})
    assert "model.states: 'k' is also a declared variable's name" in message


def test_a_declared_value_reference_in_the_states_range_is_refused(tmp_path):
    message = refusal(tmp_path, parameter("k", 1000), {})
    assert "vr must be an integer in 0..999" in message

def test_an_enumeration_gets_an_integer_alias_after_all_declared_variables(tmp_path):
    from lxml import etree
    model = fmu_build.load_model(write_tables(tmp_path, MODE + parameter("mode", 3, 'type = "Mode"')
                                              + parameter("p", 2), {}))
    described = etree.fromstring(fmu_build.model_description(model))
    variables = described.findall("ModelVariables/ScalarVariable")
    assert [v.get("name") for v in variables] == ["mode", "p", "mode_code"]
    alias = variables[-1]
    assert alias.get("valueReference") == "3" and alias.get("causality") == "parameter"
    assert alias[0].tag == "Integer" and alias[0].attrib == {"min": "1", "max": "2", "start": "1"}
    assert "1 = on, 2 = off" in alias.get("description")
    assert "mode_code" not in fmu_build.variables_header(model)  # one value in C: the enumeration's


def test_a_variable_named_like_an_enumerations_alias_is_refused(tmp_path):
    assert refusal(tmp_path, MODE + parameter("mode", 3, 'type = "Mode"') + parameter("mode_code", 4), {}) == (
        "models/M/variables.toml: variable 'mode_code' takes the name of the Integer alias of the enumeration "
        "'mode' (see integer_aliases); rename it")
