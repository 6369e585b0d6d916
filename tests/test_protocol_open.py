"""What experiment scripts do with a bad data set or checkpoint: one line and exit 2."""

import pytest

from picksim import protocol
from picksim.bench.registry import WEIGHTS_DIR


def refused(capsys, call, *args):
    with pytest.raises(SystemExit) as stop:
        call(*args)
    err = capsys.readouterr().err
    assert stop.value.code == 2 and err.count("\n") == 1 and err.startswith("probe: ")
    return err


def test_a_missing_or_corrupt_checkpoint_is_one_line(capsys, tmp_path):
    refused(capsys, protocol.open_model, str(tmp_path / "none.pt"), "latent", "probe")
    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_bytes(b"not a checkpoint")
    refused(capsys, protocol.open_model, str(corrupt), "maskrcnn", "probe")


def test_a_checkpoint_of_another_kind_is_one_line(capsys):
    refused(capsys, protocol.open_model, str(WEIGHTS_DIR / "maskrcnn.pt"), "latent", "probe")


def test_a_spatial_latent_is_no_global_one(capsys):
    err = refused(capsys, protocol.open_global_latent, str(WEIGHTS_DIR / "latent_spatial.pt"),
                  "probe")
    assert "no global z" in err
    assert protocol.open_global_latent(str(WEIGHTS_DIR / "latent.pt"), "probe") is not None


def test_a_missing_data_set_names_the_command_that_makes_it(capsys, tmp_path):
    err = refused(capsys, protocol.open_data_set, str(tmp_path / "none"), "val", "probe")
    assert protocol.GENERATE_DATA_SET in err
