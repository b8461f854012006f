"""Bad input gets a ValueError naming the argument; degenerate scenes give a correct empty render."""

import pytest
import torch

import wsplat
from tests.wsplat.scenes import make_scene


def _render(scene, **overrides):
    args = dict(means=scene.means, opacities=scene.opacities, colors=scene.colors,
                camera_from_world=scene.camera_from_world, K=scene.K, width=scene.width, height=scene.height)
    kwargs = dict(scene.kwargs)
    for key, value in overrides.items():
        (args if key in args else kwargs)[key] = value
    kwargs = {k: v for k, v in kwargs.items() if v is not None}
    return wsplat.render(*args.values(), **kwargs)


@pytest.mark.parametrize("name, value, message", [
    ("means", torch.zeros(60, 2), "means"),
    ("means", torch.zeros(60, 3, dtype=torch.float64), "means"),
    ("opacities", torch.zeros(59), "opacities"),
    ("colors", torch.zeros(60, 4), "colors"),
    ("camera_from_world", torch.eye(3), "camera_from_world"),
    ("K", torch.eye(4), "K"),
    ("radii", torch.zeros(60, 1), "radii"),
    ("features", torch.zeros(60), "features"),
    ("features", torch.zeros(60, 0), "features"),
    ("background", torch.zeros(4), "background"),
    ("width", 0, "width"),
    ("height", 2.5, "height"),
    ("near", -1.0, "near"),
    ("colors", [[0.0, 0.0, 0.0]] * 60, "colors"),
])
def test_bad_argument_is_named(name, value, message):
    """A wrong shape, dtype, type or value raises ValueError mentioning the argument."""
    with pytest.raises(ValueError, match=message):
        _render(make_scene(), **{name: value})


def test_both_or_neither_of_radii_and_scales():
    """Exactly one of radii or (scales, quats) must be given."""
    scene = make_scene()
    with pytest.raises(ValueError, match="radii"):
        _render(scene, scales=torch.ones(60, 3), quats=torch.ones(60, 4))
    with pytest.raises(ValueError, match="radii"):
        _render(scene, radii=None)
    with pytest.raises(ValueError, match="scales"):
        _render(make_scene(isotropic=False), quats=None)


def test_mismatched_camera_counts():
    """K batched with another camera count than camera_from_world is rejected."""
    scene = make_scene(cameras=3)
    with pytest.raises(ValueError, match="K"):
        _render(scene, K=scene.K.expand(2, 3, 3).contiguous())


def test_skewed_intrinsics_rejected():
    """A skewed K is rejected rather than silently rendered without skew."""
    scene = make_scene()
    K = scene.K.clone()
    K[0, 1] = 0.5
    with pytest.raises(ValueError, match="skew"):
        _render(scene, K=K)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
def test_mixed_devices_rejected():
    """Inputs on two devices raise ValueError naming the odd one."""
    scene = make_scene()
    with pytest.raises(ValueError, match="opacities"):
        _render(scene, means=scene.means.cuda())


def _assert_empty(out, background, n):
    assert torch.allclose(out.color, background.expand_as(out.color))
    assert torch.all(out.alpha == 0) and torch.all(out.depth == 0)
    assert out.visibility.shape == (n,) and torch.all(out.visibility == 0)
    assert torch.all(out.radii_px == 0)


def test_no_gaussians_gives_background(device):
    """N = 0 renders the background with zero alpha and depth, and its backward works."""
    scene = make_scene(n=0, background=True).to(device)
    view = scene.camera_from_world.clone().requires_grad_(True)
    out = _render(scene, camera_from_world=view)
    _assert_empty(out, scene.kwargs["background"], 0)
    out.color.sum().backward()
    assert torch.all(view.grad == 0)


@pytest.mark.parametrize("where", ["behind", "outside", "beyond_far", "transparent"])
def test_nothing_visible_gives_background(device, where):
    """Everything behind the camera, outside the image, past far, or below alpha 1/255 renders empty."""
    scene = make_scene(n=30, background=True)
    if where == "behind":
        scene.means[:, 2] = -scene.means[:, 2]
    elif where == "outside":
        scene.means[:, 0] += 50.0
    elif where == "beyond_far":
        scene.means[:, 2] += 100.0
    else:
        scene.opacities[:] = 1.0 / 300.0
    scene = scene.to(device)
    means = scene.means.clone().requires_grad_(True)
    out = _render(scene, means=means, far=50.0)
    _assert_empty(out, scene.kwargs["background"], 30)
    (out.color.sum() + out.depth.sum()).backward()
    assert torch.all(means.grad == 0)


@pytest.mark.parametrize("field", ["means", "opacities", "colors", "radii", "features"])
def test_non_finite_gaussian_reaches_nothing(device, field):
    """A Gaussian with a NaN or inf parameter is dropped: the image equals the render without it."""
    scene = make_scene(n=20, feature_dim=2).to(device)
    bad = {"means": scene.means, "opacities": scene.opacities, "colors": scene.colors,
           "radii": scene.kwargs["radii"], "features": scene.kwargs["features"]}[field].clone()
    bad[3] = float("nan") if field != "radii" else float("inf")
    out = _render(scene, **{field: bad})
    keep = torch.arange(20, device=device) != 3
    ref = wsplat.render(scene.means[keep], scene.opacities[keep], scene.colors[keep], scene.camera_from_world, scene.K,
                        scene.width, scene.height, radii=scene.kwargs["radii"][keep],
                        features=scene.kwargs["features"][keep])
    assert torch.isfinite(out.color).all() and torch.isfinite(out.features).all()
    assert torch.allclose(out.color, ref.color, atol=1e-6)
    assert torch.allclose(out.features, ref.features, atol=1e-6)
    assert out.radii_px[3] == 0


@pytest.mark.parametrize("field, value", [("opacities", 1.5), ("opacities", -0.2), ("radii", -0.05),
                                          ("scales", -0.05)])
def test_out_of_range_gaussian_reaches_nothing(device, field, value):
    """An opacity outside [0, 1] or a negative radius or scale is culled (not drawn as |r|, not clamped):
    the image equals the render without that Gaussian, and it gets radii_px 0 and no gradient."""
    isotropic = field != "scales"
    scene = make_scene(n=20, isotropic=isotropic).to(device)
    assert _render(scene).radii_px[3] > 0  # drawn when in range
    kwargs = dict(scene.kwargs)
    opacities = scene.opacities.clone()
    if field == "opacities":
        opacities[3] = value
    else:
        bad = kwargs[field].clone()
        bad[3] = value
        kwargs[field] = bad
    means = scene.means.clone().requires_grad_(True)
    out = wsplat.render(means, opacities, scene.colors, scene.camera_from_world, scene.K, scene.width, scene.height,
                        **kwargs)
    keep = torch.arange(20, device=device) != 3
    kept = {k: (v[keep] if k in ("radii", "scales", "quats", "features") else v) for k, v in scene.kwargs.items()}
    ref = wsplat.render(scene.means[keep], scene.opacities[keep], scene.colors[keep], scene.camera_from_world, scene.K,
                        scene.width, scene.height, **kept)
    assert torch.allclose(out.color, ref.color, atol=1e-6) and torch.allclose(out.depth, ref.depth, atol=1e-6)
    assert out.radii_px[3] == 0
    (out.color.sum() + out.depth.sum()).backward()
    assert torch.all(means.grad[3] == 0) and bool(means.grad[keep].abs().sum() > 0)


def test_non_finite_camera_culls_everything(device):
    """A NaN in camera_from_world renders the background with zero silhouette and radii_px 0 everywhere."""
    scene = make_scene(n=20, background=True).to(device)
    pose = scene.camera_from_world.clone()
    pose[0, 3] = float("nan")
    out = wsplat.render(scene.means, scene.opacities, scene.colors, pose, scene.K, scene.width, scene.height,
                        **scene.kwargs)
    _assert_empty(out, scene.kwargs["background"], 20)


def test_repeated_renders_are_identical(device):
    """Rendering the same scene twice (buffers reused) gives bit-identical images."""
    scene = make_scene(feature_dim=3).to(device)
    a = _render(scene)
    b = _render(scene)
    assert torch.equal(a.color, b.color) and torch.equal(a.depth, b.depth) and torch.equal(a.features, b.features)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
def test_cpu_and_cuda_agree():
    """The same scene rendered on CPU and CUDA agrees to 1e-5, gradients to 1e-4 relative."""
    import warp as wp

    if not wp.is_cpu_available():
        pytest.skip("this Warp build has no CPU compiler")
    scene = make_scene(n=200, width=64, height=48, isotropic=False, feature_dim=3, cameras=2)
    results = []
    for device in ("cpu", "cuda:0"):
        s = scene.to(device)
        means = s.means.clone().requires_grad_(True)
        out = _render(s, means=means)
        (out.color.square().sum() + out.depth.sum() + out.features.sum()).backward()
        results.append((out.color.cpu(), out.depth.cpu(), out.features.cpu(), means.grad.cpu()))
    for a, b in zip(results[0][:3], results[1][:3]):
        assert (a - b).abs().max() < 1e-5
    assert float((results[0][3] - results[1][3]).norm() / results[0][3].norm()) < 1e-4


def test_huge_gaussian_keeps_its_gradients(device):
    """A diverged radius (1e8 m) gives a clamped positive radii_px and still gets geometry gradients."""
    scene = make_scene(n=5).to(device)
    radii = scene.kwargs["radii"].clone()
    radii[1] = 1e8
    means = scene.means.clone().requires_grad_(True)
    out = _render(scene, means=means, radii=radii)
    assert 0 < int(out.radii_px[1]) <= 10**7
    (out.color.sum() + out.depth.sum()).backward()
    assert torch.isfinite(means.grad).all()
    assert float(means.grad[1].abs().sum()) > 0


def test_many_feature_channels(device):
    """D = 300 (records too wide for a shared-memory batch) still matches the dense reference."""
    from tests.wsplat.dense_reference import render_dense

    scene = make_scene(n=25, width=20, height=18, feature_dim=300)
    ref = render_dense(*scene.args(), **scene.kwargs)
    out = _render(scene.to(device))
    assert out.features.shape == (18, 20, 300)
    assert (out.features.cpu() - ref.features).abs().max() < 1e-4
    assert (out.color.cpu() - ref.color).abs().max() < 1e-4


def test_in_place_change_before_backward_is_reported(device):
    """Editing an input in place between forward and backward raises instead of giving wrong gradients."""
    scene = make_scene().to(device)
    means = scene.means.clone().requires_grad_(True)
    moved = means * 1.0
    out = _render(scene, means=moved)
    with torch.no_grad():
        moved.add_(0.1)
    with pytest.raises(RuntimeError, match="modified by an inplace operation"):
        out.color.sum().backward()


def test_fast_array_views_equal_warp_from_torch():
    """launcher.array_view builds Warp array descriptors itself on the packed path; for every layout
    the renderer passes they must equal wp.from_torch's, strided column views included."""
    import warp as wp

    from wsplat.kernels.channels import channel_vector
    from wsplat.kernels.record import SplatRecord
    from wsplat.launcher import array_view

    rows = torch.zeros(4, 10)
    cases = [(torch.zeros(10, 2), wp.vec2), (torch.zeros(7), None), (torch.zeros(5, dtype=torch.int32), None),
             (torch.zeros(3, 4, 4), wp.mat44), (rows[:, 0:2], wp.vec2), (rows[:, 6], None), (rows[:, 2:5], wp.vec3),
             (torch.zeros(6, 2, dtype=torch.int32), None), (torch.zeros(0, 3), wp.vec3), (torch.zeros(3), wp.vec3),
             (torch.zeros(5, 19), channel_vector(19)), (torch.zeros(8, 8), SplatRecord)]
    from wsplat import settings

    for tensor, dtype in cases:
        with settings.overridden(launch="packed"):
            ours = array_view(tensor, dtype)
        want = wp.from_torch(tensor, dtype=dtype, requires_grad=False, return_ctype=True)
        n = want.ndim
        assert (ours.data, ours.grad, ours.ndim) == (want.data, want.grad, n), (tuple(tensor.shape), dtype)
        assert list(ours.shape)[:n] == list(want.shape)[:n] and list(ours.strides)[:n] == list(want.strides)[:n]


@pytest.mark.parametrize("name", ["warp_v1", "nonsense", "warp_unculled"])
def test_unknown_compositing_variant_is_refused(name):
    """A misspelt variant must not silently time or run another one: refused when configured, and from
    the environment at the first render, naming the variable."""
    from wsplat import settings

    with pytest.raises(ValueError, match="composite: unknown compositing variant"):
        settings.configure(composite=name)
    with pytest.raises(ValueError, match="WSPLAT_COMPOSITE: .*unknown compositing variant"):
        settings.from_environment({"WSPLAT_COMPOSITE": name})


@pytest.mark.parametrize("text", ["0", "-2", "four"])
def test_bad_cpu_thread_count_is_refused(text):
    from wsplat import settings

    with pytest.raises(ValueError, match="WSPLAT_CPU_THREADS"):
        settings.from_environment({"WSPLAT_CPU_THREADS": text})
    if text != "four":
        with pytest.raises(ValueError, match="cpu_threads"):
            settings.configure(cpu_threads=int(text))


def test_settings_fall_back_to_the_environment_and_restore():
    from wsplat import settings

    assert settings.from_environment({}) == settings.Settings()
    assert settings.from_environment({"WSPLAT_COMPOSITE": "simple", "WSPLAT_CPU_THREADS": "3"}) == \
        settings.Settings("simple", 3)
    before = settings.current()
    with settings.overridden(composite="simple") as inside:
        assert inside.composite == "simple" and settings.current().cpu_threads == before.cpu_threads
    assert settings.current() == before


def test_the_old_variant_name_warp_means_culled():
    """'warp', the culled variant's old name, is still accepted (configured or from the environment) and
    plans the same kernels as 'culled'."""
    from wsplat import settings, variants

    assert settings.Settings(composite="warp").composite == "culled"
    assert settings.from_environment({"WSPLAT_COMPOSITE": "warp"}).composite == "culled"
    assert variants.plan_composite("warp", True, 3) == variants.plan_composite("culled", True, 3)
    assert variants.plan_composite(None, True, 3).variant is variants.BATCHED_VARIANTS["culled"]


def test_the_launch_path_setting_is_checked_and_restored():
    """WSPLAT_LAUNCH and configure(launch=) take 'packed', 'public' or nothing; anything else is refused
    naming the setting, and overridden() restores the launcher's path with the settings."""
    from wsplat import launcher, settings

    assert settings.from_environment({"WSPLAT_LAUNCH": "public"}).launch == "public"
    with pytest.raises(ValueError, match="WSPLAT_LAUNCH: launch: unknown launch path 'fast'"):
        settings.from_environment({"WSPLAT_LAUNCH": "fast"})
    with pytest.raises(ValueError, match="launch: unknown launch path"):
        settings.configure(launch="fast")
    before = launcher.launch_path()
    with settings.overridden(launch="public"):
        assert launcher.launch_path() == "public"
    assert launcher.launch_path() == before


def _with(tensor: torch.Tensor, index, value) -> torch.Tensor:
    changed = tensor.clone()
    changed[index] = value
    return changed


def _scaled(pose, factor):
    return _with(pose, (slice(0, 3), slice(0, 3)), pose[:3, :3] * factor)


_POSE = make_scene().camera_from_world


@pytest.mark.parametrize("pose, problem", [
    (_scaled(_POSE, 1.1), "not a rotation"),
    (_with(_POSE, (0, 1), 0.3), "not a rotation"),  # sheared
    (_POSE @ torch.diag(torch.tensor([1.0, 1.0, -1.0, 1.0])), "reflection"),
    (_scaled(_POSE, 0.0), "not a rotation"),  # singular
    (_with(_POSE, (3, 2), 1.0), "last row"),
    (_with(_POSE, (3, 3), 2.0), "last row"),
])
def test_a_pose_that_is_not_rigid_is_refused(pose, problem):
    """A scaled, sheared, reflected or singular camera_from_world, or one whose last row is not
    [0, 0, 0, 1], is a ValueError naming it (rendered as it was, it gave a wrong image without a word);
    in a batch the message names the camera."""
    with pytest.raises(ValueError, match=f"camera_from_world: .*{problem}"):
        _render(make_scene(), camera_from_world=pose)
    batch = torch.stack([_POSE, pose])
    with pytest.raises(ValueError, match=rf"camera_from_world\[1\]: .*{problem}"):
        _render(make_scene(), camera_from_world=batch)


def test_a_rigid_pose_within_float32_rounding_is_accepted():
    """A rotation orthonormal only to float32 rounding (as composed poses are) renders as the exact one."""
    scene = make_scene()
    nearly = _scaled(scene.camera_from_world, 1.0 + 3e-7)
    assert torch.allclose(_render(scene, camera_from_world=nearly).color, _render(scene).color, atol=1e-5)


@pytest.mark.parametrize("index, value, problem", [
    ((2, 2), 2.0, "last row"),
    ((2, 0), 0.1, "last row"),
    ((0, 0), -30.0, "positive focal"),
    ((1, 1), 0.0, "positive focal"),
    ((0, 2), float("inf"), "finite"),
    ((1, 2), float("nan"), "finite"),
])
def test_bad_intrinsics_are_refused(index, value, problem):
    """A K whose last row is not [0, 0, 1], with a non-positive focal length or a non-finite entry is a
    ValueError naming K."""
    scene = make_scene()
    with pytest.raises(ValueError, match=f"K.*{problem}"):
        _render(scene, K=_with(scene.K, index, value))
    with pytest.raises(ValueError, match=f"K.*{problem}"):
        wsplat.visibility(scene.means, scene.opacities, scene.camera_from_world, _with(scene.K, index, value),
                          scene.width, scene.height, radii=scene.kwargs["radii"])


@pytest.mark.parametrize("value", [float("nan"), float("inf"), -float("inf")])
def test_a_non_finite_background_is_refused(value):
    """A NaN or infinite background is a ValueError naming it (it filled every uncovered pixel with it)."""
    with pytest.raises(ValueError, match="background must be finite"):
        _render(make_scene(), background=torch.tensor([0.0, value, 0.0]))


def test_sizes_past_the_renderers_limits_are_refused_before_allocating():
    """An image of more pixels than the renderer indexes, or more camera x Gaussian pairs than it sorts,
    is a ValueError naming the argument, not an allocator error (or a machine out of memory)."""
    with pytest.raises(ValueError, match="width x height"):
        _render(make_scene(), width=100_000, height=100_000)
    n, cameras = 2**20, 1025
    with pytest.raises(ValueError, match="means and camera_from_world"):
        wsplat.render(torch.zeros(n, 3), torch.zeros(n), torch.zeros(n, 3), torch.eye(4).expand(cameras, 4, 4),
                      make_scene().K, 8, 8, radii=torch.zeros(n))


def test_numpy_sizes_and_clip_distances_are_accepted():
    """width and height may be any integer (np.int64 from a shape or a config), near and far any real."""
    import numpy as np

    scene = make_scene()
    out = _render(scene, width=np.int64(scene.width), height=np.int32(scene.height), near=np.float32(0.01),
                  far=np.float64(100.0))
    assert torch.equal(out.color, _render(scene, far=100.0).color)
    with pytest.raises(ValueError, match="width"):
        _render(scene, width=True)


@pytest.mark.parametrize("how", ["numpy", "data"])
def test_intrinsics_changed_in_place_behind_autograd_are_used(how):
    """K changed through the numpy array behind it (torch.from_numpy) or through K.data, neither of which
    moves its version counter, renders with the new values, not the cached old ones."""
    import numpy as np

    scene = make_scene()
    values = scene.K.numpy().copy()
    K = torch.from_numpy(values)
    before = _render(scene, K=K).color
    if how == "numpy":
        values[0, 0] *= 2.0
        values[1, 2] += 3.0
    else:
        K.data[0, 0] *= 2.0
        K.data[1, 2] += 3.0
    expected = _render(scene, K=torch.from_numpy(np.array(K.numpy()))).color
    after = _render(scene, K=K).color
    assert not torch.equal(before, expected)
    assert torch.equal(after, expected)


@pytest.mark.parametrize("shape, cameras", [((3, 3), 1), ((3, 3), 3), ((3, 3, 3), 3)])
def test_the_device_gather_packs_intrinsics_as_the_cpu_cache_does(shape, cameras):
    """The packing a CUDA K gets (one gather per render, no host read) gives the CPU path's (fx, fy, cx, cy),
    for a single K, one shared by a batch, and one per camera (run here on the CPU, where CUDA is absent)."""
    import importlib

    module = importlib.import_module("wsplat.render")  # wsplat.render is also the function's name
    K = torch.tensor([[30.0, 0.0, 19.5], [0.0, 32.0, 14.5], [0.0, 0.0, 1.0]])
    if len(shape) == 3:
        K = torch.stack([K * torch.tensor([[1.0 + c, 1, 1], [1, 1.0 + c, 1], [1, 1, 1]]) for c in range(shape[0])])
    gathered = module._gathered_intrinsics(K, cameras)
    cached = module._packed_intrinsics(K, cameras, len(shape) == 3)
    assert gathered.shape == (cameras, 4) and torch.equal(gathered, cached)
    last = K.reshape(-1, 3, 3)[-1]
    assert torch.equal(cached[-1], torch.tensor([last[0, 0], last[1, 1], 19.5, 14.5]))


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
def test_the_checks_of_cuda_inputs_never_wait_for_the_gpu():
    """On CUDA the argument checks and K's packing read no value back (torch's sync debug mode raises on
    any synchronising call), and the packed intrinsics follow an in-place change of K."""
    import importlib

    module = importlib.import_module("wsplat.render")
    scene = make_scene(cameras=2, isotropic=False).to("cuda:0")
    K = scene.K.clone()
    module.check_geometry(scene.means, scene.opacities, scene.camera_from_world, K, scene.width, scene.height, None,
                          scene.kwargs["scales"], scene.kwargs["quats"], 0.01, 1e4)  # makes the gather's index once
    torch.cuda.synchronize()
    torch.cuda.set_sync_debug_mode("error")
    try:
        geometry = module.check_geometry(scene.means, scene.opacities, scene.camera_from_world, K, scene.width,
                                         scene.height, None, scene.kwargs["scales"], scene.kwargs["quats"], 0.01, 1e4)
        K.data[0, 0] = 50.0
        again = module.check_geometry(scene.means, scene.opacities, scene.camera_from_world, K, scene.width,
                                      scene.height, None, scene.kwargs["scales"], scene.kwargs["quats"], 0.01, 1e4)
    finally:
        torch.cuda.set_sync_debug_mode(0)
    assert geometry.intrinsics.shape == (2, 4) and float(geometry.intrinsics[1, 0]) == 30.0
    assert float(again.intrinsics[1, 0]) == 50.0
