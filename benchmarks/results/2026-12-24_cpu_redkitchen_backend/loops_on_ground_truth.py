import sys, numpy as np, torch
from neds_slam import datasets
from neds_slam.configs import load_config
from neds_slam.slam.back_end.loop_closure import LoopDetector
from neds_slam.slam.view import View
cfg = load_config("tum", overrides={"loops": {"enabled": True, "min_inlier_fraction": float(sys.argv[1])}})
ds = datasets.open("../shared/data/redkitchen-dev", cfg.dataset)
K = torch.as_tensor(ds.K, dtype=torch.float32)
det = LoopDetector(cfg.loops, K)
gt = ds.gt_world_from_camera()
kfs = []
for i in range(0, len(ds), 10):
    f = ds[i]
    v = View(frame_index=i, color=torch.from_numpy(f.color).float(), depth=torch.from_numpy(f.depth).float(),
             camera_from_world=torch.from_numpy(np.linalg.inv(gt[i])).float())
    det.add(v); kfs.append(v)
    edge = det.detect(v, kfs)
    if edge:
        truth = np.linalg.inv(gt[edge.new]) @ gt[edge.old]  # new_from_old = camera_from_world[new] @ world_from_camera[old]
        err = np.linalg.inv(truth) @ edge.new_from_old
        ang = np.degrees(np.arccos(np.clip((np.trace(err[:3, :3]) - 1) / 2, -1, 1)))
        print("LOOP", edge.old, edge.new, edge.matches, round(edge.inlier_fraction, 3), "error cm", round(100 * np.linalg.norm(err[:3, 3]), 2), "deg", round(ang, 2))

# the farthest-apart frames that look at the same place: centre distance and view-direction angle
c = gt[:, :3, 3]; z = gt[:, :3, 2]
best = [(np.linalg.norm(c[a]-c[b]), a, b) for a in range(0, 250, 10) for b in range(a + 100, 250, 10) if z[a] @ z[b] > 0.9]
print("nearest revisits (cm, a, b):", sorted(best)[:5] and [(round(100*d,1), a, b) for d, a, b in sorted(best)[:5]])
