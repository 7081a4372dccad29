"""report.md's J table and compute row, from what a run's summary says."""
from angle_coverage_ros.report import step_text, table_times


def test_the_j_table_lists_the_papers_times_and_the_missions_end():
    assert table_times(40.0) == [10.0, 20.0, 30.0, 40.0]          # the paper's Fig. 3a times
    assert table_times(5.0) == [5.0]                               # shorter than 10 s: its end
    assert table_times(25.0) == [10.0, 20.0, 25.0]
    assert table_times(60.0) == [10.0, 20.0, 30.0, 40.0, 50.0, 60.0]
    assert table_times(200.0) == [50.0, 100.0, 150.0, 200.0]        # long: its quarters


def test_a_paced_round_is_not_set_beside_the_papers_step():
    assert step_text({"mean_step_ms": 0.1234}) == "0.123 ms (the paper: 57.9 ms)"
    assert step_text({"mean_step_ms": 0.1234, "pace": 0.0}) == "0.123 ms (the paper: 57.9 ms)"
    paced = step_text({"mean_step_ms": 100.064, "pace": 1.0})
    assert paced.startswith("100.064 ms, paced at 1 x real time") and "paper" not in paced
    assert step_text({"mean_step_ms": None}).startswith("n/a (free-running")
