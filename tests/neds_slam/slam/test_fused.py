"""neds_slam.slam.fused: the fused tracking and mapping losses and the pose kernels equal their torch forms."""

import pytest
import torch

from neds_slam.slam.fused import fused_mapping_loss, fused_tracking_loss, keep_best_pose, pose_matrix
from neds_slam.slam.losses import mapping_loss, tracking_loss


def _frame(device, seed: int, height: int = 23, width: int = 31):
    g = torch.Generator().manual_seed(seed)
    rendered = dict(rendered_color=torch.rand(height, width, 3, generator=g),
                    rendered_depth=torch.rand(height, width, generator=g) * 4,
                    rendered_alpha=torch.rand(height, width, generator=g))
    color = torch.rand(height, width, 3, generator=g)
    depth = torch.rand(height, width, generator=g) * 4
    depth[depth < 1.0] = 0.0  # invalid pixels
    rendered = {k: v.to(device).requires_grad_(True) for k, v in rendered.items()}
    return rendered, color.to(device), depth.to(device)


@pytest.mark.parametrize("normalise_depth", [False, True])
def test_tracking_loss_value_and_gradients_match_torch(device, normalise_depth):
    """Same loss and same gradients (under a non-unit upstream gradient) as losses.tracking_loss."""
    rendered, color, depth = _frame(device, seed=3)
    options = dict(silhouette_threshold=0.4, color_weight=0.5, depth_weight=1.3, normalise_depth=normalise_depth)
    names = list(rendered)
    reference = tracking_loss(*rendered.values(), color, depth, **options)
    ref_grads = torch.autograd.grad(2.5 * reference, [rendered[n] for n in names], allow_unused=True)
    fused = fused_tracking_loss(*rendered.values(), color, depth, **options)
    grads = torch.autograd.grad(2.5 * fused, [rendered[n] for n in names], allow_unused=True)
    torch.testing.assert_close(fused, reference, rtol=1e-5, atol=1e-3)
    for name, got, want in zip(names, grads, ref_grads):
        if want is None:  # the silhouette only through the depth normalisation
            assert got is None or torch.all(got == 0), name
        else:
            torch.testing.assert_close(got, want, rtol=1e-5, atol=1e-6, msg=name)
    assert fused.item() > 0


def test_tracking_loss_masks_non_finite_pixels(device):
    """A NaN rendered outside the mask (no measured depth) does not reach the loss or the gradient."""
    rendered, color, depth = _frame(device, seed=4)
    with torch.no_grad():
        depth[0, 0] = 0.0
        rendered["rendered_color"][0, 0, 1] = float("nan")
    loss = fused_tracking_loss(*rendered.values(), color, depth, silhouette_threshold=0.0, color_weight=1.0, depth_weight=1.0)
    loss.backward()
    assert torch.isfinite(loss) and torch.isfinite(rendered["rendered_color"].grad).all()


def test_tracking_loss_shape_errors_name_the_argument(device):
    """A mis-shaped input is refused with its name."""
    rendered, color, depth = _frame(device, seed=5)
    with pytest.raises(ValueError, match="color"):
        fused_tracking_loss(*rendered.values(), color[:, :-1], depth, silhouette_threshold=0.5, color_weight=1.0,
                            depth_weight=1.0)


@pytest.mark.parametrize("l1_weight", [0.8, 1.0])
def test_mapping_loss_value_and_gradients_match_torch(device, l1_weight):
    """Same loss and gradients (SSIM through the valid-mode window, both L1 terms) as losses.mapping_loss."""
    rendered, color, depth = _frame(device, seed=8, height=26, width=33)
    rendered.pop("rendered_alpha")
    options = dict(color_weight=0.5, depth_weight=1.2, l1_weight=l1_weight)
    reference = mapping_loss(*rendered.values(), color, depth, **options)
    ref_grads = torch.autograd.grad(1.7 * reference, list(rendered.values()))
    fused = fused_mapping_loss(*rendered.values(), color, depth, **options)
    grads = torch.autograd.grad(1.7 * fused, list(rendered.values()))
    torch.testing.assert_close(fused, reference, rtol=1e-5, atol=1e-6)
    for name, got, want in zip(rendered, grads, ref_grads):
        torch.testing.assert_close(got, want, rtol=1e-4, atol=1e-7, msg=name)


def test_mapping_loss_without_measured_depth(device):
    """A frame with no valid depth has a zero depth term and zero depth gradient, not a division by zero."""
    rendered, color, depth = _frame(device, seed=9)
    rendered.pop("rendered_alpha")
    depth = torch.zeros_like(depth)
    loss = fused_mapping_loss(*rendered.values(), color, depth, color_weight=1.0, depth_weight=1.0, l1_weight=0.8)
    loss.backward()
    reference = mapping_loss(*(t.detach() for t in rendered.values()), color, depth, color_weight=1.0, depth_weight=1.0,
                             l1_weight=0.8)
    torch.testing.assert_close(loss.detach(), reference, rtol=1e-5, atol=1e-6)
    assert torch.all(rendered["rendered_depth"].grad == 0)


def test_mapping_loss_refuses_images_smaller_than_the_window(device):
    """SSIM needs an 11-pixel window: smaller images are refused by name."""
    rendered, color, depth = _frame(device, seed=10, height=8, width=20)
    with pytest.raises(ValueError, match="SSIM window"):
        fused_mapping_loss(rendered["rendered_color"], rendered["rendered_depth"], color, depth, color_weight=1.0,
                           depth_weight=1.0, l1_weight=0.8)


def test_pose_matrix_and_gradient_match_torch(device):
    """pose_matrix equals poses.pose_from_quat_translation, with the same gradients, for a non-unit q."""
    from neds_slam.common.poses import pose_from_quat_translation
    g = torch.Generator().manual_seed(11)
    quat = (torch.randn(4, generator=g) * 1.7).to(device).requires_grad_(True)
    trans = torch.randn(3, generator=g).to(device).requires_grad_(True)
    cotangent = torch.randn(4, 4, generator=g).to(device)
    reference = pose_from_quat_translation(quat, trans)
    ref_grads = torch.autograd.grad((reference * cotangent).sum(), [quat, trans])
    fused = pose_matrix(quat, trans)
    grads = torch.autograd.grad((fused * cotangent).sum(), [quat, trans])
    torch.testing.assert_close(fused, reference, rtol=1e-5, atol=1e-6)
    for got, want in zip(grads, ref_grads):
        torch.testing.assert_close(got, want, rtol=1e-4, atol=1e-6)


def test_keep_best_pose_takes_only_finite_improvements(device):
    """A lower finite loss replaces the best; a higher one or NaN leaves it."""
    best = (torch.tensor(2.0, device=device), torch.zeros(4, device=device), torch.zeros(3, device=device))
    quat, trans = torch.tensor([1.0, 2, 3, 4], device=device), torch.tensor([5.0, 6, 7], device=device)
    keep_best_pose(torch.tensor(3.0, device=device), quat, trans, *best)
    assert best[0].item() == 2.0 and torch.all(best[1] == 0)
    keep_best_pose(torch.tensor(float("nan"), device=device), quat, trans, *best)
    assert best[0].item() == 2.0 and torch.all(best[2] == 0)
    keep_best_pose(torch.tensor(1.5, device=device), quat, trans, *best)
    assert best[0].item() == 1.5 and torch.equal(best[1], quat) and torch.equal(best[2], trans)
