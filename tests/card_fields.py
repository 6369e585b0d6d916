"""The rule a weights card's model_config is read by, shared by the tests that hold a card
against the model it describes (the loaded file, the recipe that makes it)."""

from __future__ import annotations

from typing import Any

from segmentation.latent_build import UNFORMED_OFF


def assert_card_describes(written: dict[str, Any], config: dict[str, Any], form: Any) -> None:
    """`written` (a card's model_config) describes `config` (a model config's fields as JSON),
    of form `form`: the fields both have agree (a card written before a field existed lacks
    it); a card written before forms were stored lists every form's fields, and those this
    form has no place for are at their off values, the layout naming the spatial form."""
    assert {k: config[k] for k in written if k in config} == {
        k: v for k, v in written.items() if k in config}
    unplaced = set(written) - set(config)
    assert unplaced <= set(UNFORMED_OFF)
    assert {k: written[k] for k in unplaced - {"layout"}} == {
        k: UNFORMED_OFF[k] for k in unplaced - {"layout"}}
    if "layout" in unplaced:
        assert (written["layout"] == "spatial") == (form == "spatial")
