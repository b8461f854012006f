"""The tracked pose as one small kernel each way, and the best-pose bookkeeping of the tracking loop.

camera_from_world = [[R(q), t], [0, 1]] with R(q) = P(q) / |q|^2, P the quadratic form of a wxyz
quaternion (poses.quat_to_rotmat's formula), so any non-zero q works and the gradient has no component
along q. Each kernel runs as a single thread: the work is tiny, the point is one launch instead of the
dozen small torch operations (forward) and fifteen (backward) that the torch form costs per iteration.
"""

import warp as wp


@wp.func
def unnormalised_rotation(q: wp.vec4) -> wp.mat33:
    """P(q) = |q|^2 R(q) for q = (w, x, y, z)."""
    w = q[0]
    x = q[1]
    y = q[2]
    z = q[3]
    return wp.mat33(w * w + x * x - y * y - z * z, 2.0 * (x * y - w * z), 2.0 * (x * z + w * y),
                    2.0 * (x * y + w * z), w * w - x * x + y * y - z * z, 2.0 * (y * z - w * x),
                    2.0 * (x * z - w * y), 2.0 * (y * z + w * x), w * w - x * x - y * y + z * z)


@wp.func
def frobenius(a: wp.mat33, b: wp.mat33) -> float:
    return wp.ddot(a, b)


@wp.kernel(enable_backward=False)
def pose_from_quat_translation_kernel(quat: wp.array(dtype=wp.vec4), translation: wp.array(dtype=wp.vec3),
                                      out_pose: wp.array(dtype=wp.mat44)):
    q = quat[0]
    t = translation[0]
    r = unnormalised_rotation(q) / wp.dot(q, q)
    out_pose[0] = wp.mat44(r[0, 0], r[0, 1], r[0, 2], t[0],
                           r[1, 0], r[1, 1], r[1, 2], t[1],
                           r[2, 0], r[2, 1], r[2, 2], t[2],
                           0.0, 0.0, 0.0, 1.0)


@wp.kernel(enable_backward=False)
def pose_from_quat_translation_backward(quat: wp.array(dtype=wp.vec4), adj_pose: wp.array(dtype=wp.mat44),
                                        out_adj_quat: wp.array(dtype=wp.vec4),
                                        out_adj_translation: wp.array(dtype=wp.vec3)):
    q = quat[0]
    g4 = adj_pose[0]
    g = wp.mat33(g4[0, 0], g4[0, 1], g4[0, 2], g4[1, 0], g4[1, 1], g4[1, 2], g4[2, 0], g4[2, 1], g4[2, 2])
    w = q[0]
    x = q[1]
    y = q[2]
    z = q[3]
    n = wp.dot(q, q)
    r = unnormalised_rotation(q) / n
    # dP/dw, dP/dx, dP/dy, dP/dz (each entry of P is quadratic in q).
    dw = wp.mat33(2.0 * w, -2.0 * z, 2.0 * y, 2.0 * z, 2.0 * w, -2.0 * x, -2.0 * y, 2.0 * x, 2.0 * w)
    dx = wp.mat33(2.0 * x, 2.0 * y, 2.0 * z, 2.0 * y, -2.0 * x, -2.0 * w, 2.0 * z, 2.0 * w, -2.0 * x)
    dy = wp.mat33(-2.0 * y, 2.0 * x, 2.0 * w, 2.0 * x, 2.0 * y, 2.0 * z, -2.0 * w, 2.0 * z, -2.0 * y)
    dz = wp.mat33(-2.0 * z, -2.0 * w, 2.0 * x, 2.0 * w, -2.0 * z, 2.0 * y, 2.0 * x, 2.0 * y, 2.0 * z)
    # d(P / n)/dq_c = dP/dq_c / n - 2 q_c P / n^2 = (dP/dq_c - 2 q_c R) / n.
    gr = frobenius(g, r)
    out_adj_quat[0] = wp.vec4(frobenius(g, dw) - 2.0 * w * gr, frobenius(g, dx) - 2.0 * x * gr,
                              frobenius(g, dy) - 2.0 * y * gr, frobenius(g, dz) - 2.0 * z * gr) / n
    out_adj_translation[0] = wp.vec3(g4[0, 3], g4[1, 3], g4[2, 3])


@wp.kernel(enable_backward=False)
def keep_best_pose(loss: wp.array(dtype=float), quat: wp.array(dtype=wp.vec4), translation: wp.array(dtype=wp.vec3),
                   best_loss: wp.array(dtype=float), best_quat: wp.array(dtype=wp.vec4),
                   best_translation: wp.array(dtype=wp.vec3)):
    """best_* = the current pose and loss when the loss is finite and lower than the best so far."""
    value = loss[0]
    if wp.isfinite(value) and value < best_loss[0]:
        best_loss[0] = value
        best_quat[0] = quat[0]
        best_translation[0] = translation[0]
