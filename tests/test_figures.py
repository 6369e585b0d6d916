"""Documents that cannot go stale: the quoted tables (README and docs/) are what their
result files render to, and every picture in docs/img is stamped with the current protocol."""

from __future__ import annotations

import re

import numpy as np
import pytest
from experiment_script import load_script
from PIL import Image

from picksim.protocol import PROTOCOL_VERSION
from picksim.provenance import ROOT

figures = load_script("figures")

QUOTED = [(doc.relative_to(ROOT).as_posix(), name, body) for doc in figures.documents()
          for name, body in figures.readme_blocks(doc.read_text()).items()]
BLOCKS = {name: body for _, name, body in QUOTED}


def test_the_documents_quote_every_table_the_script_makes_once():
    names = [name for _, name, _ in QUOTED]
    assert sorted(names) == sorted(figures.TABLES), names


@pytest.mark.parametrize("name", sorted(figures.TABLES))
def test_a_quoted_table_is_what_its_result_file_renders_to(name):
    assert BLOCKS[name] == figures.table_block(name), \
        f"the quoted {name} table is stale: run python experiments/figures.py"


def test_every_picture_in_docs_img_is_made_by_the_script():
    made = set(figures.pictures(40))
    present = {p.name for p in (ROOT / "docs" / "img").glob("*.png")}
    assert present == made


@pytest.mark.parametrize("name", sorted(figures.pictures(40)))
def test_a_picture_is_stamped_with_the_current_protocol(name):
    source_result, _ = figures.pictures(40)[name]
    protocol, source = figures.read_stamp(ROOT / "docs" / "img" / name)
    assert protocol == PROTOCOL_VERSION, f"docs/img/{name} shows protocol {protocol}"
    assert source
    if source_result is not None:
        assert figures.result_protocol(figures.result(source_result)) == protocol
        assert source == f"experiments/results/{source_result}.json"


def test_every_picture_a_document_shows_exists():
    for doc in figures.documents():
        text = doc.read_text()
        for link in re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", text):
            assert (doc.parent / link).is_file(), f"{doc.name} shows a missing {link}"


def test_a_stamp_reads_back_and_an_unstamped_picture_has_none(tmp_path):
    path = tmp_path / "p.png"
    Image.fromarray(np.zeros((20, 30, 3), np.uint8)).save(path)
    assert figures.read_stamp(path) == (None, None)
    figures.stamp(path, "9.9", "a test")
    assert figures.read_stamp(path) == ("9.9", "a test")
    assert Image.open(path).size == (30, 20 + figures.FOOTER_PX)


def test_a_result_without_its_protocol_takes_its_commits():
    assert figures.result_protocol({"protocol": "2.3", "rows": []}) == "2.3"
    assert figures.result_protocol({"rows": [{"protocol": "2.2"}]}) == "2.2"
    assert figures.result_protocol({"commit": "not a commit"}) is None
    with pytest.raises(ValueError, match="several protocols"):
        figures.result_protocol({"protocol": "2.3", "rows": [{"protocol": "2.2"}]})
