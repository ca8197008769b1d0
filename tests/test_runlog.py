import json
from dataclasses import asdict

import pytest

from mfrl.runlog import (
    LogError,
    RunLog,
    Sample,
    TornLineWarning,
    WriteError,
    config_diff,
    read_samples,
    repair_log,
)


def sample(i: int) -> Sample:
    return Sample(
        i=i,
        rung="grid",
        rung_index=0,
        state=[0.0, 0.0],
        action=1,
        next_state=[0.0, -1.0],
        reward=-1.0,
        done=False,
        variance=0.5,
    )


def test_append_and_read_back(tmp_path):
    path = tmp_path / "samples.jsonl"
    with RunLog(path) as log:
        for i in range(3):
            log.append(sample(i))
    assert [s.i for s in read_samples(path)] == [0, 1, 2]
    with RunLog(path) as log:  # append-only: reopening keeps what is there
        log.append(sample(3))
    assert [s.i for s in read_samples(path)] == [0, 1, 2, 3]


def test_written_lines_are_visible_before_close(tmp_path):
    path = tmp_path / "samples.jsonl"
    log = RunLog(path)
    log.append(sample(0))
    assert len(list(read_samples(path))) == 1  # flushed as it goes
    log.close()


def test_torn_last_line_is_dropped_and_repaired(tmp_path):
    path = tmp_path / "samples.jsonl"
    with RunLog(path) as log:
        log.append(sample(0))
        log.append(sample(1))
    with open(path, "a") as fh:
        fh.write('{"i": 2, "rung": "gr')  # a write cut short by kill -9
    assert [s.i for s in read_samples(path)] == [0, 1]
    with pytest.warns(TornLineWarning, match=r"samples.jsonl:3: dropped a half-written"):
        log = RunLog(path)
    with log:
        log.append(sample(2))
    assert [s.i for s in read_samples(path)] == [0, 1, 2]


def write_lines(path, lines: list[str]) -> None:
    path.write_text("".join(lines))


def line(i: int, **changes) -> str:
    return json.dumps({**asdict(sample(i)), **changes}) + "\n"


@pytest.mark.parametrize("tail", ['{"i": 2, "rung": "gr\n', "\x00\x00\x00\n", '{"i": 2}'])
def test_invalid_last_line_is_cut_with_a_warning(tmp_path, tail):
    """A half-written last line (no newline, or not JSON at the very end) is dropped, and the
    file is truncated so the next append starts on a line of its own."""
    path = tmp_path / "samples.jsonl"
    write_lines(path, [line(0), line(1), tail])
    with pytest.warns(TornLineWarning, match=r"samples.jsonl:3:"):
        assert repair_log(path)
    assert path.read_text() == line(0) + line(1)
    assert not repair_log(path)  # nothing left to cut
    with RunLog(path) as log:
        log.append(sample(2))
    assert [s.i for s in read_samples(path, strict=True)] == [0, 1, 2]


@pytest.mark.parametrize(
    ("lines", "where", "says"),
    [
        ([line(0), '{"i": 1, "rung"\n', line(2)], 2, "not a JSON object"),
        ([line(0), "\n", line(1)], 2, "not a JSON object"),
        ([line(0), '{"i": 1, "colour": 3}\n', line(2)], 2, "not a sample"),
        ([line(0), line(1), line(1), line(2)], 3, "i=1 where i=2 was expected: repeats"),
        ([line(0), line(2), line(3)], 2, "i=2 where i=1 was expected: skips"),
        ([line(0), line(1, rung_index=2)], 2, "rung_index 2 is not a rung of the 2-rung"),
    ],
)
def test_a_bad_line_is_one_error_naming_file_and_line(tmp_path, lines, where, says):
    path = tmp_path / "samples.jsonl"
    write_lines(path, lines)
    with pytest.raises(LogError) as e:
        list(read_samples(path, n_rungs=2, strict=True))
    assert str(e.value).startswith(f"{path}:{where}: ") and says in str(e.value)
    assert "\n" not in str(e.value)


def test_strict_reading_refuses_even_a_torn_last_line(tmp_path):
    path = tmp_path / "samples.jsonl"
    write_lines(path, [line(0), '{"i": 1'])
    assert [s.i for s in read_samples(path)] == [0]
    with pytest.raises(LogError, match=r"samples\.jsonl:2: .*no newline"):
        list(read_samples(path, strict=True))


def test_a_log_that_cannot_be_written_is_one_line(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    with pytest.raises(WriteError, match=r"cannot write .*file/samples.jsonl: Not a directory"):
        RunLog(blocker / "samples.jsonl")


def test_config_diff_names_dotted_keys():
    old = {"seed": 1, "ladder": ["grid", "grid"], "rungs": [{"noise": 0.1}, {"noise": 0.2}]}
    new = {"seed": 7, "ladder": ["grid", "grid"], "rungs": [{"noise": 0.1}, {"noise": 0.3}]}
    assert config_diff(old, new) == [("seed", 1, 7), ("rungs[1].noise", 0.2, 0.3)]
