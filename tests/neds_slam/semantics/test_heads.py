"""Segmentation heads: the dataset's labels, offline predictions, and the seeded noisy simulation."""

import numpy as np
import pytest
from dataclasses import replace

from neds_slam import datasets
from neds_slam.configs import NoisyHeadConfig
from neds_slam.datasets.errors import DatasetError
from neds_slam.datasets.image_io import write_labels
from neds_slam.evaluation.semantic import miou
from neds_slam.semantics.fusion import read_class_names
from neds_slam.semantics.heads import GroundTruthHead, NoisyHead, PredictedHead

CLEAN = NoisyHeadConfig(seed=0, object_flip_probability=0.0, region_flips=0, boundary_px=0.0)


def _noisy(dataset, config):
    return NoisyHead(dataset, 16, config, read_class_names(dataset.root, 16))


def test_gt_head_is_the_dataset_labels(tiny_dataset):
    """`gt` returns frame.semantics unchanged."""
    frame = tiny_dataset[2]
    assert np.array_equal(GroundTruthHead(tiny_dataset, 16).labels(frame), frame.semantics)


def test_gt_head_without_labels_names_the_folder(tiny_scene, tmp_path):
    """Asking for `gt` on a sequence without label images is an error naming the dataset."""
    import shutil

    copy = tmp_path / "nolabels"
    shutil.copytree(tiny_scene, copy)
    shutil.rmtree(copy / "semantic")
    with pytest.raises(DatasetError, match="no label images"):
        GroundTruthHead(datasets.open(copy), 16)


def test_gt_ids_beyond_the_class_count_are_an_error(tiny_dataset):
    """A label id >= num_classes is refused, naming the frame."""
    with pytest.raises(DatasetError, match="not below the class count 3"):
        GroundTruthHead(tiny_dataset, 3).labels(tiny_dataset[0])


def test_predicted_head_reads_resizes_and_checks(tiny_scene, tmp_path):
    """semantic_pred/ files are read by frame index, resized to the frame, and checked."""
    import shutil

    copy = tmp_path / "pred"
    shutil.copytree(tiny_scene, copy)
    (copy / "semantic_pred").mkdir()
    for i in range(6):
        write_labels(copy / "semantic_pred" / f"{i:06d}.png", np.full((18, 24), i + 1, np.int64))
    dataset = datasets.open(copy)
    head = PredictedHead(dataset, 16)
    labels = head.labels(dataset[3])
    assert labels.shape == (36, 48) and bool((labels == 4).all())
    write_labels(copy / "semantic_pred" / "000004.png", np.full((18, 24), 20, np.int64))
    with pytest.raises(DatasetError, match="000004.png.*not below the class count 16"):
        head.labels(dataset[4])
    with pytest.raises(DatasetError, match="000004.png.*not below the class count 16"):
        head.check_files(dataset)  # what a run calls before its first frame
    (copy / "semantic_pred" / "000005.png").unlink()
    with pytest.raises(DatasetError, match=r"semantic_pred.*frame\(s\) 5"):
        PredictedHead(dataset, 16)


def test_noisy_head_without_noise_is_the_ground_truth(tiny_dataset):
    """With every corruption off the simulation returns the GT labels (its mIoU is 1)."""
    head = _noisy(tiny_dataset, CLEAN)
    frame = tiny_dataset[1]
    assert np.array_equal(head.labels(frame), frame.semantics)


def test_noisy_head_is_deterministic_per_seed(tiny_dataset):
    """The same seed and frame give the same labels; another seed or frame gives others."""
    config = NoisyHeadConfig(seed=3, object_flip_probability=0.5)
    frame = tiny_dataset[1]
    a, b = _noisy(tiny_dataset, config).labels(frame), _noisy(tiny_dataset, config).labels(frame)
    assert np.array_equal(a, b)
    other = _noisy(tiny_dataset, replace(config, seed=4)).labels(frame)
    assert not np.array_equal(a, other)


def test_noisy_head_flips_every_object_at_probability_one(tiny_dataset):
    """At flip probability 1 every labelled pixel of an object with a confusable class changes class."""
    frame = tiny_dataset[0]
    labels = _noisy(tiny_dataset, replace(CLEAN, object_flip_probability=1.0)).labels(frame)
    labelled = frame.semantics > 0
    assert bool((labels[labelled] != frame.semantics[labelled]).all())
    assert bool((labels[~labelled] == 0).all())


def test_noisy_head_miou_falls_with_its_noise(tiny_dataset):
    """More flips, blobs and boundary shift give a lower mIoU against the GT."""
    def score(config):
        frames = [tiny_dataset[i] for i in range(6)]
        head = _noisy(tiny_dataset, config)
        return miou(np.stack([head.labels(f) for f in frames]), np.stack([f.semantics for f in frames])).miou
    clean = score(CLEAN)
    mild = score(NoisyHeadConfig(object_flip_probability=0.1, region_flips=1, boundary_px=1.0))
    heavy = score(NoisyHeadConfig(object_flip_probability=0.5, region_flips=4, boundary_px=4.0))
    assert clean == 1.0 and clean > mild > heavy
