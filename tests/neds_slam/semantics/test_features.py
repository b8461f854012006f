"""2D inputs of SCFF: sensor relative depth, precomputed feature files, the simulated features."""

import shutil

import numpy as np
import pytest
import torch

from neds_slam import datasets
from neds_slam.datasets.errors import DatasetError
from neds_slam.semantics.features import FileFeatures, SensorSpatial, SimulatedFeatures


def test_sensor_spatial_is_normalised_inverse_depth_with_holes_filled():
    """Nearer is larger, values span [0, 1], and an invalid pixel gets its neighbours' value."""
    depth = torch.linspace(1.0, 4.0, 20).repeat(10, 1)
    depth[5, 10] = 0.0
    out = SensorSpatial().spatial(None, None, depth)
    assert out.shape == (1, 10, 20)
    assert float(out.min()) == 0.0 and float(out.max()) == 1.0
    assert float(out[0, 0, 0]) > float(out[0, 0, -1])
    assert abs(float(out[0, 5, 10]) - float(out[0, 4, 10])) < 0.05


def test_flat_spatial_map_is_zero():
    """A constant depth (nothing to tell apart) normalises to zeros, not to a 0/0."""
    out = SensorSpatial().spatial(None, None, torch.full((4, 5), 2.0))
    assert torch.equal(out, torch.zeros(1, 4, 5))


def test_simulated_features_are_instance_consistent(tiny_dataset):
    """Patches of one instance are closer to each other than to another instance's, frame to frame."""
    sim = SimulatedFeatures(tiny_dataset, patch_px=4)
    a = sim.features(tiny_dataset[0], torch.zeros(1))
    b = sim.features(tiny_dataset[1], torch.zeros(1))
    assert a.shape == (384, 9, 12)
    same_frame_again = sim.features(tiny_dataset[0], torch.zeros(1))
    assert torch.equal(a, same_frame_again)  # seeded per frame
    # One instance's embedding: the pure-instance patches of frame 0 and 1 against another instance's.
    from neds_slam.datasets.image_io import read_labels
    inst0 = read_labels(sim.instances.path(0))[::4, ::4][:9, :12]
    inst1 = read_labels(sim.instances.path(1))[::4, ::4][:9, :12]
    ids = [i for i in np.unique(inst0) if (inst0 == i).sum() >= 2 and (inst1 == i).sum() >= 2]
    assert len(ids) >= 2
    mean = lambda f, inst, i: f[:, torch.from_numpy(inst == i)].mean(dim=1)
    same = torch.dist(mean(a, inst0, ids[0]), mean(b, inst1, ids[0]))
    other = torch.dist(mean(a, inst0, ids[0]), mean(b, inst1, ids[1]))
    assert float(same) < float(other)


def test_simulated_features_need_the_scene_files(tiny_scene, tmp_path):
    """A scene without semantic_sim.json is an error naming the file and who writes it."""
    copy = tmp_path / "nosim"
    shutil.copytree(tiny_scene, copy)
    (copy / "semantic_sim.json").unlink()
    with pytest.raises(DatasetError, match="semantic_sim.json.*neds-slam synth"):
        SimulatedFeatures(datasets.open(copy), 14)


def test_feature_files_are_read_and_checked(tiny_scene, tmp_path):
    """features/<index>.npy arrays come back channels-first; a wrong shape or NaN names the file."""
    copy = tmp_path / "files"
    shutil.copytree(tiny_scene, copy)
    (copy / "features").mkdir()
    for i in range(6):
        np.save(copy / "features" / f"{i:06d}.npy", np.full((3, 4, 8), i, np.float16))
    dataset = datasets.open(copy)
    source = FileFeatures(dataset)
    assert source.channels == 8
    out = source.features(dataset[2], torch.zeros(1))
    assert out.shape == (8, 3, 4) and float(out[0, 0, 0]) == 2.0
    np.save(copy / "features" / "000003.npy", np.zeros((3, 4, 7), np.float32))
    with pytest.raises(DatasetError, match="000003.npy.*7 channels"):
        source.features(dataset[3], torch.zeros(1))
    np.save(copy / "features" / "000004.npy", np.full((3, 4, 8), np.nan, np.float32))
    with pytest.raises(DatasetError, match="000004.npy.*NaN"):
        source.features(dataset[4], torch.zeros(1))
    np.save(copy / "features" / "000000.npy", np.zeros((3, 4), np.float32))
    with pytest.raises(DatasetError, match=r"000000.npy.*\[h, w, C\]"):
        FileFeatures(dataset)
