"""One weights-file format for the transforms' networks (``transforms.save_weights`` / ``load_weights``)."""

import pytest
import torch


def test_one_weights_format_for_every_network_and_the_shipped_files_of_the_older_layouts_load(tmp_path):
    """transforms.save_weights/load_weights serve the denoiser, the segmentation net and the encoder; the
    shipped files (written before the format was named) load as they are; a file of one kind is refused
    as another with a line naming both."""
    from transforms import ScoreDenoise, load_weights, save_weights
    from transforms.pointnet import ENCODER_FILE, WEIGHTS_DIR
    from transforms.segmentation import SEGMENT_FILE

    for name, kind in [(ENCODER_FILE, "pointnet_encoder"), (SEGMENT_FILE, "segment"), ("denoise.pt", "score_denoise")]:
        blob = load_weights(WEIGHTS_DIR / name, kind)
        assert blob["kind"] == kind and blob["state_dict"] and blob["config"]
    shipped = ScoreDenoise.pretrained()
    path = save_weights(shipped.model, "score_denoise", tmp_path / "d.pt", {"seed": 1}, settings={"steps": 3})
    again = ScoreDenoise.from_file(path)
    assert again.steps == 3 and again.model.config == shipped.model.config
    assert all(torch.equal(a, b) for a, b in zip(again.model.state_dict().values(), shipped.model.state_dict().values()))
    with pytest.raises(ValueError, match=r"d.pt' holds 'score_denoise', expected a 'segment' weights file"):
        load_weights(path, "segment")
    with pytest.raises(ValueError, match="unknown weights kind 'policy'"):
        load_weights(path, "policy")
    assert not list(tmp_path.glob(".*.tmp"))  # written through a temp file, which is gone
