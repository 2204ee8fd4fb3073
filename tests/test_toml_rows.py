"""The one-row-a-line TOML writer of the data files, and the two commands that write
demonstration sets with it: what they write reads back as written, and an existing file
is kept unless ``--force``."""

from __future__ import annotations

import math

import pytest
import tomllib

from optimizers.common.toml_rows import array_of_tables, inline_table, toml_value


def test_rows_read_back_as_written_one_line_each():
    rows = [{"plant_seed": 2**63 - 1, "sequence": [2, 0, 1] * 7, "energy": 706110.3395595277},
            {"plant_seed": 0, "sequence": [], "energy": 1e-300, "note": 'a "quoted" \\ é'}]
    top = {"base": "ua-robust-v2:first-circle-physical", "made": {"tried": [True, False]}}
    text = array_of_tables({"base": top["base"]}, "plants", rows, comments=["made by me"])
    assert tomllib.loads(text) == {"base": top["base"], "plants": rows}
    assert text.startswith("# made by me\n")
    assert len(text.splitlines()) == 1 + 1 + (2 + 3) + (2 + 4)  # a key a line, not an element
    assert tomllib.loads(f"x = {inline_table(top['made'])}") == {"x": top["made"]}
    assert tomllib.loads(f"x = {inline_table({'a b': 1.5})}") == {"x": {"a b": 1.5}}


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, None, {"a": 1}, b"x", 1j])
def test_a_value_the_files_do_not_hold_is_refused_not_written_wrong(value):
    with pytest.raises(ValueError, match="cannot write"):
        toml_value([1, value])


def test_an_existing_plant_set_is_kept_without_force(tmp_path, capsys):
    from helpers_bad_files import exits_2, one_line_error

    from optimizers.datasets.plant_demonstrations import main

    out = tmp_path / "plants.toml"
    out.write_text("kept")
    exits_2(main, ["ua-robust-v2:first-circle-physical", "--plants", "2", "--out", str(out)])
    one_line_error(capsys, 2, "--out", "exists", "--force")
    assert out.read_text() == "kept"
    assert main(["ua-robust-v2:first-circle-physical", "--plants", "3", "--out", str(out),
                 "--force"]) == 0  # fmt: skip
    table = tomllib.loads(out.read_text())
    assert table["base"] == "ua-robust-v2:first-circle-physical"
    assert 0 < len(table["plants"]) <= 3
    assert all(len(row["sequence"]) == 20 for row in table["plants"])


def test_an_existing_layout_set_is_kept_without_force(tmp_path, capsys):
    from helpers_bad_files import exits_2, one_line_error

    from optimizers.cli.plan_demonstrations import main

    out = tmp_path / "layouts.toml"
    out.write_text("kept")
    exits_2(main, ["--layouts", "40000:1", "--out", str(out)])
    one_line_error(capsys, 2, "--out", "exists", "--force")
    assert out.read_text() == "kept"
