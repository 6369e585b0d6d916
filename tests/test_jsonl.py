from segmentation.jsonl import read_jsonl


def test_whole_lines_are_read_and_a_torn_last_line_is_reported(tmp_path):
    path = tmp_path / "log.jsonl"
    assert read_jsonl(path) == ([], False)
    path.write_text('{"a": 1}\n{"a": 2}\n{"a": 3')
    assert read_jsonl(path) == ([{"a": 1}, {"a": 2}], True)
    path.write_text('{"a": 1}\n')
    assert read_jsonl(path) == ([{"a": 1}], False)
