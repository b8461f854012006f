"""The run's semantic system: per-frame head labels and codes, SCFF's online training, the mapping term,
and decoding rendered codes to classes.

When things happen (docs/semantics.md has the whole schedule):
- every mapped frame: the head's labels, the 2D features, and the frame's per-pixel codes from the current
  networks (new Gaussians take the code of the pixel they are made from);
- every keyframe, before its codes are made and before mapping: `scff_iterations` Adam steps of the SCFF
  network, encoder and decoder on cross-entropy against the head's labels, alternating the new keyframe
  with earlier ones kept in a replay buffer;
- every mapping iteration: lambda_s x the semantic term on the rendered codes of the drawn view (Eq. 8);
  its gradient reaches the Gaussians' codes (and, through the render, their geometry) and the decoder,
  which takes one Adam step per iteration.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

import torch

from neds_slam.configs import (CodeBookLayout, CodeDecoderKind, ConfigError, LabelReadout, SemanticMappingLoss, SemanticRepresentation,
                               SemanticsConfig, to_tree)
from neds_slam.datasets.base import Frame
from neds_slam.semantics.codec import CodeBookDecoder, CodeEncoder, make_decoder, resolve_layout
from neds_slam.semantics.features import make_feature_source, make_spatial_source
from neds_slam.semantics.heads import make_head
from neds_slam.semantics.loss import code_book_l1, label_color_l1, labelled_cross_entropy
from neds_slam.semantics.palette import nearest_label, palette
from neds_slam.semantics.readout import classes_of_weights, one_hot_present
from neds_slam.common.timing import synchronized_now
from neds_slam.common.value_range import out_of_range
from neds_slam.configs.ranges import RANGES
from neds_slam.semantics.scff import FUSED_CHANNELS, ScffNetwork
from neds_slam.common.text_files import parse_json

SEMANTICS_FILE_VERSION = 4
"""4: the code book's layout as built (`code_book`: palette or sphere); 3: the readout (`readout`:
rendered_code or gaussian_classes); 2: the decoder's kind (`decoder`: code_book or mlp); 1 (an MLP decoder)
and 2 are still read, as rendered_code readouts, and 1-3 as sphere code books."""


@dataclass(frozen=True)
class FrameSemantics:
    """One frame's semantic inputs on the run's device.

    Attributes:
        labels: [H, W] int64 head labels (0 = unlabeled).
        codes: [H, W, D] float32 per-pixel codes (or label colours) for new Gaussians.
    """

    labels: torch.Tensor
    codes: torch.Tensor


@dataclass
class SemanticTimers:
    """Seconds spent in the 2D path (device-synchronised): head + features + codes per mapped frame, and
    the SCFF training per keyframe."""

    frames: int = 0
    frame_s: float = 0.0
    keyframes: int = 0
    scff_s: float = 0.0


def read_class_names(root: Path, num_classes: int, known: dict[int, str] | None = None) -> dict[int, str]:
    """Class id -> name: `known` (a loader's own table, ScanNet's NYU40), else `<root>/classes.json` where
    present, else 'class <id>'; 0 is 'unlabeled'."""
    names = {i: f"class {i}" for i in range(num_classes)}
    path = Path(root) / "classes.json"
    if known:
        names.update({k: v for k, v in known.items() if k < num_classes})
    elif path.is_file():
        names.update({int(k): str(v) for k, v in parse_json(path.read_text()).items() if int(k) < num_classes})
    names[0] = "unlabeled"
    return names


def resolve_num_classes(config: SemanticsConfig, dataset) -> int:
    """semantics.num_classes, else the dataset's (classes.json); an error naming the key without either."""
    count = config.num_classes if config.num_classes is not None else dataset.num_classes
    if count is None:
        raise ConfigError(f"semantics.num_classes: {dataset.root} states no class count (no classes.json); set it")
    if count < 2:
        raise ConfigError(f"semantics.num_classes: need at least 2 (0 = unlabeled), got {count}")
    return int(count)


class SemanticNetworks(torch.nn.Module):
    """SCFF, the optional encoder and the decoder, as one module (one state dict, one optimiser)."""

    def __init__(self, config: SemanticsConfig, semantic_channels: int | None, spatial: bool, num_classes: int):
        super().__init__()
        self.scff = ScffNetwork(semantic_channels, spatial)
        self.encoder = CodeEncoder(config.code_dim) if config.encoder else None
        layout = resolve_layout(config.code_book.value, config.gaussian_dim, num_classes)
        self.decoder = make_decoder(config.decoder.value, config.gaussian_dim, num_classes, config.decoder_hidden,
                                    code_book=layout)

    def codes(self, semantic: torch.Tensor | None, spatial: torch.Tensor | None, size: tuple[int, int],
              crop: tuple[int, int, int, int] | None = None) -> torch.Tensor:
        """Per-pixel codes [P, D] of the frame (or of the `crop` window, row-major): the encoder's output,
        or the 32 fused channels without one."""
        return self.codes_and_penalty(semantic, spatial, size, crop)[0]

    def codes_and_penalty(self, semantic: torch.Tensor | None, spatial: torch.Tensor | None, size: tuple[int, int],
                          crop: tuple[int, int, int, int] | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """`codes`, and the mean square of the encoder's pre-sigmoid values (0 without an encoder)."""
        fused = self.scff(semantic, spatial, size, crop).reshape(FUSED_CHANNELS, -1).T
        if self.encoder is None:
            return fused, fused.new_zeros(())
        z, codes = self.encoder.logits_and_codes(fused)
        return codes, z.square().mean()


class SemanticSystem:
    """Everything semantic in one run.

    Args:
        config: the semantics section (must be enabled).
        dataset: the opened sequence (for its labels, files and class list).
        device: where the map lives.
        seed: seeds the networks' initialisation and the replay draws (the global RNG is untouched).
    """

    def __init__(self, config: SemanticsConfig, dataset, device: torch.device, *, seed: int = 0):
        if not config.enabled:
            raise ValueError("config: semantics.enabled is false")
        if config.decoder is CodeDecoderKind.CODE_BOOK and not config.encoder:
            raise ConfigError("semantics.decoder: the code book needs codes in [0, 1], from the encoder; "
                              "with encoder: false use decoder: mlp and mapping_loss: cross_entropy")
        if (config.mapping_loss is SemanticMappingLoss.CODE_BOOK_L1 and config.representation is SemanticRepresentation.CODES
                and config.decoder is not CodeDecoderKind.CODE_BOOK):
            raise ConfigError("semantics.mapping_loss: code_book_l1 needs decoder: code_book (its points are the "
                              "targets); with decoder: mlp use mapping_loss: cross_entropy")
        if (config.representation is SemanticRepresentation.CODES and config.decoder is CodeDecoderKind.CODE_BOOK
                and config.code_book is CodeBookLayout.PALETTE and config.code_dim != 3):
            raise ConfigError(f"semantics.code_book: palette places 3-d codes (the label colours), not "
                              f"{config.code_dim}-d ones; with code_dim: {config.code_dim} use code_book: sphere")
        self.config = config
        self.device = torch.device(device)
        self.num_classes = resolve_num_classes(config, dataset)
        self.class_names = read_class_names(dataset.root, self.num_classes, getattr(dataset, "class_names", None))
        self.head = make_head(config, dataset, self.num_classes, self.class_names)
        self.timers = SemanticTimers()
        self._palette = torch.from_numpy(palette(self.num_classes)).to(self.device)
        self.networks: SemanticNetworks | None = None
        # The newest keyframe plus `replay_keyframes` earlier ones.
        self.replay: deque = deque(maxlen=config.replay_keyframes + 1)
        self._generator = torch.Generator().manual_seed(seed + 31)
        self.features = self.spatial = None
        self.decoder_optimizer: torch.optim.Optimizer | None = None  # label colours and the code book: none
        if config.representation is SemanticRepresentation.CODES:
            self.features = make_feature_source(config, dataset, self.device)
            self.spatial = make_spatial_source(config, self.device)
            if self.features is None and self.spatial is None:
                raise ConfigError("semantics.features, semantics.spatial: codes need at least one 2D input (both are 'none')")
            with torch.random.fork_rng(devices=[]):
                torch.manual_seed(seed)
                self.networks = SemanticNetworks(config, None if self.features is None else self.features.channels,
                                                 self.spatial is not None, self.num_classes).to(self.device)
            # The convolutions need a small step (at 0.002 two of three trials on the synthetic room
            # collapsed to a few classes, 2D mIoU 0.03-0.09) and the MLPs a large one (at the
            # convolutions' rate the 3-d bottleneck had not separated rare classes after 600 steps):
            # docs/benchmarks.md, "How the defaults were chosen".
            convs = [p for n, p in self.networks.named_parameters() if n.startswith("scff.")]
            mlps = [p for n, p in self.networks.named_parameters() if not n.startswith("scff.")]
            self.scff_optimizer = torch.optim.Adam([{"params": convs, "lr": config.scff_lr},
                                                    {"params": mlps, "lr": config.codec_lr}])
            decoder_parameters = list(self.networks.decoder.parameters())  # none for the code book
            self.decoder_optimizer = (torch.optim.Adam(decoder_parameters, lr=config.decoder_lr)
                                      if decoder_parameters else None)

    def check_files(self, dataset) -> None:
        """Check the per-frame files the semantic path reads beyond the dataset's own (the predicted label
        PNGs, the feature .npy files) before the first frame; the GT labels' ids are checked with the
        dataset's frames (`reads_dataset_labels`)."""
        for source in (self.head, self.features):
            check = getattr(source, "check_files", None)
            if check is not None:
                check(dataset)

    # ------------------------------------------------------------------------------------- properties
    @property
    def gaussian_dim(self) -> int:
        return self.config.gaussian_dim

    @property
    def code_book_layout(self) -> str | None:
        """The code book's layout as built ("palette" or "sphere"), None without a code book."""
        if self.networks is None or not isinstance(self.networks.decoder, CodeBookDecoder):
            return None
        return self.networks.decoder.layout

    @property
    def feature_range(self) -> tuple[float, float] | None:
        """The range the map keeps each Gaussian's codes in: [0, 1] for encoder codes and label colours."""
        if self.config.representation is SemanticRepresentation.LABEL_COLORS or self.config.encoder:
            return (0.0, 1.0)
        return None

    @property
    def simulated_inputs(self) -> list[str]:
        """Which inputs are simulations (for metrics.json and tables)."""
        out = ["head"] if getattr(self.head, "simulated", False) else []
        return out + (["features"] if self.features is not None and self.features.simulated else [])

    # -------------------------------------------------------------------------------------- per frame
    def frame_inputs(self, frame: Frame, color: torch.Tensor, depth: torch.Tensor, *, keyframe: bool) -> FrameSemantics:
        """The frame's head labels and per-pixel codes; on a keyframe, SCFF learns from it first."""
        start = synchronized_now(self.device)
        labels = torch.from_numpy(self.head.labels(frame)).to(self.device)
        if self.networks is None:
            codes = self._palette[labels]
        else:
            size = tuple(depth.shape)
            semantic = None if self.features is None else self.features.features(frame, color)
            spatial = None if self.spatial is None else self.spatial.spatial(frame, color, depth)
            if keyframe:
                self.replay.append((semantic, spatial, labels.to(torch.int16)))
                scff_start = synchronized_now(self.device)
                self._train_scff()
                self.timers.scff_s += synchronized_now(self.device) - scff_start
                self.timers.keyframes += 1
            with torch.no_grad():
                codes = self.networks.codes(semantic, spatial, size).reshape(*size, -1)
        self.timers.frames += 1
        self.timers.frame_s += synchronized_now(self.device) - start
        return FrameSemantics(labels, codes.contiguous())

    def _train_scff(self) -> None:
        """`scff_iterations` Adam steps on the newest keyframe (even steps) and replayed ones (odd steps)."""
        assert self.networks is not None
        self.networks.train()
        for iteration in range(self.config.scff_iterations):
            pick = len(self.replay) - 1
            if iteration % 2 == 1 and len(self.replay) > 1:
                pick = int(torch.randint(len(self.replay) - 1, (1,), generator=self._generator))
            semantic, spatial, labels = self.replay[pick]
            size = tuple(labels.shape)
            crop = self._draw_crop(size)
            top, left, rows, cols = crop
            codes, penalty = self.networks.codes_and_penalty(semantic, spatial, size, crop)
            target = labels[top:top + rows, left:left + cols].reshape(-1).long()
            loss = labelled_cross_entropy(self.networks.decoder(codes), target, balanced=self.config.balanced_classes,
                                          label_smoothing=self.config.label_smoothing, present_classes_only=True)
            loss = loss + self.config.code_penalty * penalty
            self.scff_optimizer.zero_grad(set_to_none=True)
            loss.backward()
            self.scff_optimizer.step()
        # The last step's gradients must not leak into the decoder's next mapping step.
        self.scff_optimizer.zero_grad(set_to_none=True)
        self.networks.eval()

    def _draw_crop(self, size: tuple[int, int]) -> tuple[int, int, int, int]:
        """A random window of at most `scff_crop_px` square in an image of `size` = (H, W)."""
        rows, cols = min(size[0], self.config.scff_crop_px), min(size[1], self.config.scff_crop_px)
        top = int(torch.randint(size[0] - rows + 1, (1,), generator=self._generator))
        left = int(torch.randint(size[1] - cols + 1, (1,), generator=self._generator))
        return top, left, rows, cols

    # -------------------------------------------------------------------------------------- mapping
    def mapping_term(self, rendered: torch.Tensor, labels: torch.Tensor, alpha: torch.Tensor | None = None) -> torch.Tensor:
        """lambda_s x the semantic term for one rendered view: rendered [H, W, D], labels [H, W], and the
        render's alpha [H, W] (used by the code book's L1; None: taken as 1).

        With `mapping_loss: code_book_l1`, the L1 to the code-book points of the labels (`code_book_l1`).
        With codes and the cross-entropy, the value is the cross-entropy with the full softmax, and so is the codes' gradient
        (through a detached copy of the decoder: a code is pushed out of every wrong class's region); the
        decoder's gradient (when it learns in mapping, `decoder_lr` > 0) comes from a softmax over the
        classes the view holds, on detached codes, added with zero value, so that it does not forget the
        classes this view lacks."""
        if self.networks is None:
            return self.config.loss_weight * label_color_l1(rendered, self._palette[labels], labels)
        decoder = self.networks.decoder
        flat, target = rendered.reshape(-1, rendered.shape[-1]), labels.reshape(-1)
        if self.config.mapping_loss is SemanticMappingLoss.CODE_BOOK_L1:
            return self.config.loss_weight * code_book_l1(flat, decoder.points, target,
                                                          None if alpha is None else alpha.reshape(-1))
        options = {"balanced": self.config.balanced_classes, "label_smoothing": self.config.label_smoothing}
        if self.decoder_optimizer is None:  # a fixed decoder: the term trains the codes alone
            return self.config.loss_weight * labelled_cross_entropy(decoder(flat), target, **options)
        frozen = {name: p.detach() for name, p in decoder.named_parameters()}
        codes_term = labelled_cross_entropy(torch.func.functional_call(decoder, frozen, (flat,)), target, **options)
        if self.config.decoder_lr <= 0:
            return self.config.loss_weight * codes_term
        decoder_term = labelled_cross_entropy(decoder(flat.detach()), target, present_classes_only=True, **options)
        return self.config.loss_weight * (codes_term + decoder_term - decoder_term.detach())

    def after_mapping_step(self) -> None:
        """The decoder's Adam step on what the mapping term gave it (nothing for label colours or a decoder
        frozen in mapping, `decoder_lr` 0)."""
        if self.decoder_optimizer is not None and self.config.decoder_lr > 0:
            self.decoder_optimizer.step()
            self.decoder_optimizer.zero_grad(set_to_none=True)

    # -------------------------------------------------------------------------------------- decoding
    @torch.no_grad()
    def predicted_labels(self, frame: Frame, color: torch.Tensor, depth: torch.Tensor) -> torch.Tensor | None:
        """The 2D networks' own classes [H, W] for a frame (decoder(encoder(SCFF(F_df, F_ds))), no map), or
        None for label colours: set beside the map's decoded render, it tells a class the networks never
        learned apart from one the map lost."""
        if self.networks is None:
            return None
        semantic = None if self.features is None else self.features.features(frame, color)
        spatial = None if self.spatial is None else self.spatial.spatial(frame, color, depth)
        codes = self.networks.codes(semantic, spatial, tuple(depth.shape))
        return self.networks.decoder.classes(codes).reshape(depth.shape)

    @torch.no_grad()
    def decode(self, rendered: torch.Tensor) -> torch.Tensor:
        """Class ids [...] of rendered codes or label colours [..., D]."""
        if self.networks is None:
            return nearest_label(rendered, self.num_classes)
        return self.networks.decoder.classes(rendered)

    @torch.no_grad()
    def readout_channels(self, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        """What to composite, per Gaussian, to read a view's classes (`readout_labels`): the codes
        themselves for `readout: rendered_code`, a one-hot of each Gaussian's decoded class otherwise.

        Args:
            features: [N, D] the map's per-Gaussian codes (or label colours).

        Returns:
            (channels [N, K], present [K] class ids of the one-hot columns, or None for codes).
        """
        if self.config.readout is LabelReadout.RENDERED_CODE:
            return features, None
        return one_hot_present(self.decode(features))

    @torch.no_grad()
    def readout_labels(self, composited: torch.Tensor, present: torch.Tensor | None) -> torch.Tensor:
        """Class ids [H, W] of a view whose channels came from `readout_channels` ([H, W, K] composited)."""
        return self.decode(composited) if present is None else classes_of_weights(composited, present)

    # -------------------------------------------------------------------------------- state and files
    def state_dict(self) -> dict:
        """Networks, optimisers, replay buffer (CPU) and timers, for checkpoints."""
        state: dict = {"timers": vars(self.timers).copy(), "generator": self._generator.get_state()}
        if self.networks is not None:
            state.update(networks=self.networks.state_dict(), scff_optimizer=self.scff_optimizer.state_dict(),
                         decoder_optimizer=None if self.decoder_optimizer is None else self.decoder_optimizer.state_dict(),
                         replay=[tuple(None if t is None else t.cpu() for t in item) for item in self.replay])
        return state

    def load_state_dict(self, state: dict) -> None:
        self.timers = SemanticTimers(**state["timers"])
        self._generator.set_state(state["generator"])
        if self.networks is not None:
            self.networks.load_state_dict(state["networks"])
            self.scff_optimizer.load_state_dict(state["scff_optimizer"])
            if self.decoder_optimizer is not None:
                self.decoder_optimizer.load_state_dict(state["decoder_optimizer"])
            self.replay.clear()
            self.replay.extend(tuple(None if t is None else t.to(self.device) for t in item) for item in state["replay"])

    def file_state(self) -> dict:
        """What `semantics.pt` keeps so a saved map can be decoded later (see `SavedSemantics`)."""
        return {"format_version": SEMANTICS_FILE_VERSION, "config": to_tree(self.config),
                "representation": self.config.representation.value, "gaussian_dim": self.gaussian_dim,
                "num_classes": self.num_classes, "class_names": {str(k): v for k, v in self.class_names.items()},
                "decoder": self.config.decoder.value, "code_book": self.code_book_layout,
                "readout": self.config.readout.value, "decoder_hidden": self.config.decoder_hidden,
                "networks": None if self.networks is None else {k: v.cpu() for k, v in self.networks.state_dict().items()}}


#: The sizes a semantics.pt states, each bounded as the config key it came from (a file stating 10^9 classes
#: allocated an 11 GB palette before anything could say so).
SAVED_SIZE_KEYS = {"num_classes": "semantics.num_classes", "gaussian_dim": "map.feature_dim",
                   "decoder_hidden": "semantics.decoder_hidden"}


def check_saved_sizes(path: str | Path, state: dict) -> None:
    """Raise ValueError naming `path` when a size the file states is not an integer within its config key's
    range (configs/ranges.py)."""
    for name, key in SAVED_SIZE_KEYS.items():
        if name not in state:
            continue
        value = state[name]
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{path}: {name}: expected an integer, got {type(value).__name__}")
        problem = out_of_range(name, value, RANGES[key])
        if problem:
            raise ValueError(f"{path}: {problem} (as {key}); not a semantics file neds-slam wrote")


@dataclass
class SavedSemantics:
    """A run's `semantics.pt`: decodes codes (or label colours) into classes without the run's dataset."""

    representation: SemanticRepresentation
    num_classes: int
    class_names: dict[int, str]
    gaussian_dim: int
    decoder: torch.nn.Module | None = field(default=None)
    #: How the run read its views as classes: `neds-slam render --semantic` reads them the same way.
    readout: LabelReadout = LabelReadout.RENDERED_CODE

    @classmethod
    def load(cls, path: str | Path, device: torch.device | str = "cpu") -> "SavedSemantics":
        state = torch.load(path, map_location="cpu", weights_only=True)
        if state.get("format_version") not in range(1, SEMANTICS_FILE_VERSION + 1):
            raise ValueError(f"{path}: unsupported semantics file version {state.get('format_version')!r}")
        representation = SemanticRepresentation(state["representation"])
        check_saved_sizes(path, state)
        decoder = None
        if representation is SemanticRepresentation.CODES:
            if state["format_version"] >= 4 and state.get("decoder") == "code_book" and not state.get("code_book"):
                raise ValueError(f"{path}: a version {state['format_version']} semantics file without its code book layout")
            # Files before version 4 hold no layout: their code books were spheres.
            decoder = make_decoder(state.get("decoder", "mlp"), int(state["gaussian_dim"]), int(state["num_classes"]),
                                   int(state["decoder_hidden"]), code_book=state.get("code_book", "sphere"))
            prefix = "decoder."
            decoder.load_state_dict({k[len(prefix):]: v for k, v in state["networks"].items() if k.startswith(prefix)})
            decoder = decoder.to(device).eval()
        return cls(representation, int(state["num_classes"]), {int(k): v for k, v in state["class_names"].items()},
                   int(state["gaussian_dim"]), decoder, LabelReadout(state.get("readout", "rendered_code")))

    @torch.no_grad()
    def decode(self, codes: torch.Tensor) -> torch.Tensor:
        """Class ids [...] of codes [..., D] (rendered per pixel or stored per Gaussian)."""
        if codes.shape[-1] != self.gaussian_dim:
            raise ValueError(f"codes: expected {self.gaussian_dim} channels, got {codes.shape[-1]}")
        if self.decoder is None:
            return nearest_label(codes, self.num_classes)
        return self.decoder.to(codes.device).classes(codes)


__all__ = ["FrameSemantics", "SavedSemantics", "SemanticNetworks", "SemanticSystem", "read_class_names",
           "resolve_num_classes"]
