"""The run's semantic system: per-frame inputs, SCFF training, the mapping term and its gradient through
the render, decoding, checkpoints and the saved decoder."""

from dataclasses import replace

import pytest
import torch

import wsplat
from neds_slam.configs import (CodeBookLayout, CodeDecoderKind, FeatureSource, SemanticMappingLoss, SemanticRepresentation, SemanticsConfig,
                               SpatialSource)
from neds_slam.semantics.fusion import SavedSemantics, SemanticSystem
from tests.wsplat.test_gradients import smooth_scene

SIM = SemanticsConfig(enabled=True, features=FeatureSource.SIM, spatial=SpatialSource.SENSOR, scff_iterations=6,
                      sim_patch_px=6)
# The learnt decoder and Eq. 8's cross-entropy (the 32-d features' only decoder; efc50ec's default).
MLP_CE = {"decoder": CodeDecoderKind.MLP, "mapping_loss": SemanticMappingLoss.CROSS_ENTROPY}


def _inputs(system, dataset, index, keyframe):
    frame = dataset[index]
    color, depth = torch.from_numpy(frame.color).to(system.device), torch.from_numpy(frame.depth).to(system.device)
    return system.frame_inputs(frame, color, depth, keyframe=keyframe)


@pytest.mark.parametrize("encoder, dim", [(True, 3), (False, 32)])
def test_frame_inputs_shapes_and_ranges(tiny_dataset, encoder, dim, device):
    """Labels [H, W] and codes [H, W, D] on the run's device: 3-d encoder codes in [0, 1], or the 32 fused
    channels."""
    system = SemanticSystem(replace(SIM, encoder=encoder, **({} if encoder else MLP_CE)), tiny_dataset, device)
    out = _inputs(system, tiny_dataset, 0, keyframe=True)
    assert out.labels.device.type == out.codes.device.type == device.type
    assert out.labels.shape == (36, 48) and out.labels.dtype == torch.int64
    assert out.codes.shape == (36, 48, dim) and system.gaussian_dim == dim
    if encoder:
        assert float(out.codes.min()) >= 0.0 and float(out.codes.max()) <= 1.0
        assert system.feature_range == (0.0, 1.0)
    else:
        assert system.feature_range is None
    assert system.timers.keyframes == 1 and system.timers.frames == 1


def test_scff_training_lowers_its_loss(tiny_dataset):
    """Repeated SCFF steps on the keyframes lower the 2D cross-entropy against the head's labels."""
    from neds_slam.semantics.loss import labelled_cross_entropy

    system = SemanticSystem(replace(SIM, scff_iterations=0), tiny_dataset, torch.device("cpu"))
    frame = tiny_dataset[0]
    color, depth = torch.from_numpy(frame.color), torch.from_numpy(frame.depth)

    def loss():
        semantic = system.features.features(frame, color)
        spatial = system.spatial.spatial(frame, color, depth)
        with torch.no_grad():
            logits = system.networks.decoder(system.networks.codes(semantic, spatial, tuple(depth.shape)))
        return float(labelled_cross_entropy(logits, torch.from_numpy(frame.semantics).reshape(-1)))

    before = loss()
    system.config = replace(system.config, scff_iterations=60)
    _inputs(system, tiny_dataset, 0, keyframe=True)
    assert loss() < 0.7 * before


def test_non_keyframes_do_not_train(tiny_dataset):
    """A mapped frame that is not a keyframe only reads the networks (weights unchanged)."""
    system = SemanticSystem(SIM, tiny_dataset, torch.device("cpu"))
    before = {k: v.clone() for k, v in system.networks.state_dict().items()}
    _inputs(system, tiny_dataset, 1, keyframe=False)
    after = system.networks.state_dict()
    assert all(torch.equal(before[k], after[k]) for k in before)


def test_label_colors_need_no_networks(tiny_dataset, device):
    """Base_S stores the head's palette colour per pixel and decodes by the nearest palette colour; its
    mapping term trains the rendered colours and its mapping step has no decoder to update."""
    system = SemanticSystem(replace(SIM, representation=SemanticRepresentation.LABEL_COLORS), tiny_dataset, device)
    out = _inputs(system, tiny_dataset, 0, keyframe=True)
    assert system.networks is None and out.codes.shape == (36, 48, 3)
    labelled = out.labels > 0
    assert torch.equal(system.decode(out.codes)[labelled], out.labels[labelled])
    rendered = torch.rand(36, 48, 3, device=device, requires_grad=True)
    system.mapping_term(rendered, out.labels).backward()
    system.after_mapping_step()
    assert float(rendered.grad.abs().sum()) > 0


def test_codes_without_any_2d_input_is_a_config_error(tiny_dataset):
    """features none and spatial none leave SCFF nothing: an error naming both keys."""
    from neds_slam.configs import ConfigError

    with pytest.raises(ConfigError, match="semantics.features, semantics.spatial"):
        SemanticSystem(replace(SIM, features=FeatureSource.NONE, spatial=SpatialSource.NONE), tiny_dataset, "cpu")


@pytest.mark.parametrize("loss", list(SemanticMappingLoss))
def test_mapping_term_gradient_reaches_codes_through_the_render(tiny_dataset, device, loss):
    """d(lambda_s term(render(codes)))/d codes, for the code book's cross-entropy and its L1, matches central
    finite differences, and pixels left unlabeled contribute nothing (all-unlabeled labels give a zero
    gradient)."""
    system = SemanticSystem(replace(SIM, loss_weight=1.0, mapping_loss=loss), tiny_dataset, device)
    scene = smooth_scene(True).to(device)
    gen = torch.Generator().manual_seed(2)
    codes = torch.rand(scene.means.shape[0], 3, generator=gen).to(device)
    labels = torch.randint(0, 16, (scene.height, scene.width), generator=gen).to(device)

    def term(c, lab=labels):
        out = wsplat.render(*scene.args(), radii=scene.kwargs["radii"], features=c)
        return system.mapping_term(out.features, lab)

    leaf = codes.clone().requires_grad_(True)
    term(leaf).backward()
    direction = torch.randn(codes.shape, generator=gen).to(device)
    # The L1 has kinks where a rendered code meets its target: a short step crosses fewer of them.
    step = 1e-2 if loss is SemanticMappingLoss.CROSS_ENTROPY else 1e-3
    with torch.no_grad():
        numeric = (float(term(codes + step * direction).double()) - float(term(codes - step * direction).double())) / (2 * step)
    analytic = float((leaf.grad * direction).sum())
    assert abs(analytic) > 1e-3
    assert abs(numeric - analytic) <= 2e-2 * abs(analytic) + 1e-4
    unlabeled = codes.clone().requires_grad_(True)
    term(unlabeled, torch.zeros_like(labels)).backward()
    assert float(unlabeled.grad.abs().max()) == 0.0


def test_decoder_in_mapping_steps_learns_only_when_asked(tiny_dataset):
    """With an MLP decoder and decoder_lr > 0 after_mapping_step applies the decoder's gradient and clears
    it; at 0 the decoder is frozen in mapping and gets no gradient at all, while the codes still do."""
    labels = torch.randint(1, 16, (6, 8))
    mlp = replace(SIM, **MLP_CE)
    system = SemanticSystem(replace(mlp, decoder_lr=0.01), tiny_dataset, torch.device("cpu"))
    weight = system.networks.decoder.net[0].weight.detach().clone()
    system.mapping_term(torch.rand(6, 8, 3), labels).backward()
    system.after_mapping_step()
    assert not torch.equal(weight, system.networks.decoder.net[0].weight)
    assert system.networks.decoder.net[0].weight.grad is None
    frozen = SemanticSystem(replace(mlp, decoder_lr=0.0), tiny_dataset, torch.device("cpu"))
    weight = frozen.networks.decoder.net[0].weight.detach().clone()
    rendered = torch.rand(6, 8, 3, requires_grad=True)
    frozen.mapping_term(rendered, labels).backward()
    frozen.after_mapping_step()
    assert torch.equal(weight, frozen.networks.decoder.net[0].weight)
    assert frozen.networks.decoder.net[0].weight.grad is None and float(rendered.grad.abs().sum()) > 0


def test_state_dict_round_trip_continues_identically(tiny_dataset):
    """A system restored from a saved state_dict (as a checkpoint stores it) produces the same codes after
    the same next keyframe."""
    import io

    a = SemanticSystem(SIM, tiny_dataset, torch.device("cpu"))
    _inputs(a, tiny_dataset, 0, keyframe=True)
    buffer = io.BytesIO()
    torch.save(a.state_dict(), buffer)
    buffer.seek(0)
    b = SemanticSystem(SIM, tiny_dataset, torch.device("cpu"), seed=5)
    b.load_state_dict(torch.load(buffer, weights_only=True))
    assert torch.equal(_inputs(a, tiny_dataset, 2, keyframe=True).codes, _inputs(b, tiny_dataset, 2, keyframe=True).codes)


def test_saved_semantics_decode_like_the_system(tiny_dataset, tmp_path, device):
    """semantics.pt alone decodes codes exactly as the run's system does, with the class names."""
    from neds_slam.common import files

    system = SemanticSystem(SIM, tiny_dataset, device)
    codes = _inputs(system, tiny_dataset, 0, keyframe=True).codes
    files.torch_save(tmp_path / "semantics.pt", system.file_state())
    saved = SavedSemantics.load(tmp_path / "semantics.pt", device)
    assert torch.equal(saved.decode(codes), system.decode(codes))
    assert saved.class_names[5] == "table" and saved.num_classes == 16
    with pytest.raises(ValueError, match="expected 3 channels"):
        saved.decode(torch.zeros(4, 2, device=device))


def test_saved_semantics_keep_the_code_book_layout(tiny_dataset, tmp_path):
    """semantics.pt names its code book's layout; a file written before the layout existed (no key)
    decodes with the sphere it was made with, so an old map keeps its classes."""
    from neds_slam.common import files

    built = {CodeBookLayout.AUTO: "palette", CodeBookLayout.PALETTE: "palette", CodeBookLayout.SPHERE: "sphere"}
    for layout, want in built.items():  # auto: the palette for the tiny dataset's 16 classes
        system = SemanticSystem(replace(SIM, code_book=layout), tiny_dataset, "cpu")
        assert system.code_book_layout == want
        files.torch_save(tmp_path / "semantics.pt", system.file_state())
        saved = SavedSemantics.load(tmp_path / "semantics.pt")
        assert saved.decoder.layout == want
        assert torch.equal(saved.decoder.points, system.networks.decoder.points)
    state = torch.load(tmp_path / "semantics.pt", weights_only=True)
    del state["code_book"]
    files.torch_save(tmp_path / "broken.pt", state)
    with pytest.raises(ValueError, match="broken.pt: a version 4 semantics file without its code book layout"):
        SavedSemantics.load(tmp_path / "broken.pt")
    state["format_version"] = 3
    files.torch_save(tmp_path / "old.pt", state)
    assert SavedSemantics.load(tmp_path / "old.pt").decoder.layout == "sphere"


def test_palette_code_book_with_other_code_dims_is_a_config_error(tiny_dataset):
    """The palette holds 3-d points: code_dim 4 with it is refused, naming the key and the way out; the
    default (auto) builds a sphere there."""
    from neds_slam.configs import ConfigError

    with pytest.raises(ConfigError, match="semantics.code_book: palette .* use code_book: sphere"):
        SemanticSystem(replace(SIM, code_dim=4, code_book=CodeBookLayout.PALETTE), tiny_dataset, "cpu")
    system = SemanticSystem(replace(SIM, code_dim=4), tiny_dataset, "cpu")  # auto: the sphere
    assert system.gaussian_dim == 4 and system.code_book_layout == "sphere"


def test_mapping_term_spares_absent_classes_in_the_decoder(tiny_dataset):
    """An MLP decoder's last-layer bias gets gradient only for the classes the view holds; the term's value
    is the full-softmax cross-entropy."""
    from neds_slam.semantics.loss import labelled_cross_entropy

    system = SemanticSystem(replace(SIM, **MLP_CE), tiny_dataset, torch.device("cpu"))
    rendered = torch.rand(6, 8, 3)
    labels = torch.where(torch.rand(6, 8) < 0.5, 1, 2)
    term = system.mapping_term(rendered, labels)
    term.backward()
    grad = system.networks.decoder.net[-1].bias.grad
    absent = [c for c in range(16) if c not in (1, 2)]
    assert torch.equal(grad[absent], torch.zeros(len(absent))) and float(grad[[1, 2]].abs().sum()) > 0
    with torch.no_grad():
        full = labelled_cross_entropy(system.networks.decoder(rendered.reshape(-1, 3)), labels.reshape(-1),
                                      balanced=True, label_smoothing=SIM.label_smoothing)
    torch.testing.assert_close(term.detach(), SIM.loss_weight * full)


def test_code_book_decoder_end_to_end(tiny_dataset, tmp_path):
    """With the fixed code book: SCFF trains the encoder only (the decoder has no parameters and no
    optimiser), the mapping term's gradient reaches the codes, a code-book run refuses the 32-d codes, and
    semantics.pt decodes as the live system does."""
    from neds_slam.configs import ConfigError

    config = replace(SIM, decoder=CodeDecoderKind.CODE_BOOK)
    system = SemanticSystem(config, tiny_dataset, torch.device("cpu"))
    assert system.decoder_optimizer is None and list(system.networks.decoder.parameters()) == []
    encoder_before = [p.detach().clone() for p in system.networks.encoder.parameters()]
    _inputs(system, tiny_dataset, 0, keyframe=True)
    assert any(not torch.equal(a, b) for a, b in zip(encoder_before, system.networks.encoder.parameters()))
    rendered = torch.rand(6, 8, 3, requires_grad=True)
    system.mapping_term(rendered, torch.randint(1, 16, (6, 8))).backward()
    system.after_mapping_step()
    assert float(rendered.grad.abs().sum()) > 0
    torch.save(system.file_state(), tmp_path / "semantics.pt")
    saved = SavedSemantics.load(tmp_path / "semantics.pt")
    codes = torch.rand(40, 3)
    assert torch.equal(saved.decode(codes), system.decode(codes))
    with pytest.raises(ConfigError, match="semantics.decoder"):
        SemanticSystem(replace(config, encoder=False), tiny_dataset, torch.device("cpu"))


def test_code_book_l1_mapping_term_and_gaussian_class_readout(tiny_dataset, tmp_path):
    """mapping_loss code_book_l1: the term is lambda_s x the L1 to the labels' code-book points, refused
    with the MLP decoder; readout gaussian_classes: one-hot channels of each Gaussian's decoded class over
    the classes present, read back as those classes, and kept in semantics.pt."""
    from neds_slam.configs import ConfigError, LabelReadout, SemanticMappingLoss
    from neds_slam.semantics.loss import code_book_l1

    config = replace(SIM, decoder=CodeDecoderKind.CODE_BOOK, mapping_loss=SemanticMappingLoss.CODE_BOOK_L1,
                     readout=LabelReadout.GAUSSIAN_CLASSES)
    system = SemanticSystem(config, tiny_dataset, torch.device("cpu"))
    rendered, labels = torch.rand(6, 8, 3), torch.randint(0, 16, (6, 8))
    expected = code_book_l1(rendered.reshape(-1, 3), system.networks.decoder.points, labels.reshape(-1))
    torch.testing.assert_close(system.mapping_term(rendered, labels), SIM.loss_weight * expected)
    codes = torch.rand(50, 3)
    channels, present = system.readout_channels(codes)
    assert channels.shape == (50, len(present)) and torch.equal(present[channels.argmax(1)], system.decode(codes))
    assert torch.equal(system.readout_labels(channels[None], present)[0], system.decode(codes))
    torch.save(system.file_state(), tmp_path / "semantics.pt")
    assert SavedSemantics.load(tmp_path / "semantics.pt").readout is LabelReadout.GAUSSIAN_CLASSES
    plain = SemanticSystem(replace(config, readout=LabelReadout.RENDERED_CODE), tiny_dataset, torch.device("cpu"))
    assert plain.readout_channels(codes) == (codes, None)
    with pytest.raises(ConfigError, match="semantics.mapping_loss"):
        SemanticSystem(replace(config, decoder=CodeDecoderKind.MLP), tiny_dataset, torch.device("cpu"))
