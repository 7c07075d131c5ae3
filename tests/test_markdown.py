"""The one Markdown table renderer (cyclo_cosim.results.markdown) the reports share: its exact bytes,
written out by hand here, since every report.md / sensitivity.md / tradeoff.md depends on them."""
import math

import numpy as np
import pandas as pd

from cyclo_cosim.results import markdown


def test_table_layout_is_pipe_rows_with_a_dash_separator():
    text = markdown.table(["a", "b c"], [["1", "x"], ["", "2"]])
    assert text == "| a | b c |\n|---|---|\n| 1 | x |\n|  | 2 |"
    assert markdown.table(["only"], []) == "| only |\n|---|"


def test_frame_formats_every_cell_and_leaves_out_the_index():
    df = pd.DataFrame({"x": [1.23456, math.nan, np.float32(2.5)], "s": ["p|q", "r", 3]},
                      index=["i0", "i1", "i2"])
    assert markdown.frame(df) == ("| x | s |\n|---|---|\n| 1.235 | p\\|q |\n| – | r |\n"
                                  "| 2.5 | 3 |")
    assert markdown.frame(df, lambda v: "·") == "| x | s |\n|---|---|\n| · | · |\n" \
        "| · | · |\n| · | · |"
    assert markdown.frame(df.reset_index(), str).splitlines()[0] == "| index | x | s |"


def test_number_and_escape():
    assert markdown.number(np.float64(1234567.0)) == "1.235e+06"
    assert markdown.number(0.5, "{:.3f}", missing="—") == "0.500"
    assert markdown.number(float("nan"), missing="—") == "—"
    assert markdown.number(7) == "7" and markdown.number(True) == "True"
    assert markdown.escape("a|b|c") == "a\\|b\\|c"


def test_report_cells_with_a_pipe_stay_in_their_column():
    """The study's and the robust mission's tables escape '|' in text cells (a failure
    reason or a label with '|' split its row into one cell too many)."""
    from cyclo_cosim.vehicle.robust_mission import _md
    from cyclo_cosim.vehicle.study import _markdown
    cells = lambda line: len(line.replace("\\|", "").strip("|").split("|"))
    study = _markdown(pd.DataFrame({"PID": ["a|b", 1.5]}, index=["status", "rmse"]))
    robust = _md(pd.DataFrame({"label": ["x|y"], "n": [2.0]}))
    for text, n in ((study, 2), (robust, 2)):
        assert all(cells(line) == n for line in text.splitlines()), text
    assert "| status | a\\|b |" in study and "| x\\|y | 2 |" in robust
