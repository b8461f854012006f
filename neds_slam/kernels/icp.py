"""Projective point-to-plane ICP, per pixel: the vertex and normal maps of a depth image, and each source
pixel's linearised residual against the reference maps (KinectFusion's data association).

Frames: the source points are in the current camera's frame; `reference_from_current` takes them to the
reference camera's frame, where the reference maps live (a render of the map at the reference pose). The
row of a source pixel is the point-to-plane residual r = n . (q - v) of its point q = reference_from_current
p against the reference vertex v and normal n at the pixel q projects to, with its derivative under a left
increment q' = q + w x q + t: J = [q x n, n] (for the update vector (w, t), radians and metres).
"""

import warp as wp

IcpRow = wp.types.vector(length=8, dtype=wp.float32)
"""One source pixel's row: J (6: the rotation part q x n, then the translation part n), r, and its weight
(0: no correspondence; Huber's weight otherwise)."""


@wp.func
def unproject(u: int, v: int, z: float, intrinsics: wp.vec4) -> wp.vec3:
    """The camera-frame point at pixel (u, v) with depth z; intrinsics are (fx, fy, cx, cy)."""
    return wp.vec3((float(u) - intrinsics[2]) * z / intrinsics[0], (float(v) - intrinsics[3]) * z / intrinsics[1], z)


@wp.func
def continuous(z: float, neighbour: float, edge_fraction: float) -> bool:
    """Whether a neighbour's depth lies on the same surface as z (both valid, within edge_fraction z)."""
    return neighbour > 0.0 and wp.abs(neighbour - z) <= edge_fraction * z


@wp.kernel(enable_backward=False)
def compute_vertex_normal_maps(
    depth: wp.array(dtype=float),
    width: int,
    height: int,
    intrinsics: wp.vec4,
    edge_fraction: float,
    out_vertices: wp.array(dtype=wp.vec3),
    out_normals: wp.array(dtype=wp.vec3),
):
    """Vertices from depth (0: invalid), normals from central differences towards the camera; a pixel
    whose four neighbours do not all lie on its surface gets a zero normal (invalid)."""
    p = wp.tid()
    u = p % width
    v = p / width
    z = depth[p]
    vertex = wp.vec3(0.0, 0.0, 0.0)
    normal = wp.vec3(0.0, 0.0, 0.0)
    if z > 0.0:
        vertex = unproject(u, v, z, intrinsics)
        if u > 0 and u < width - 1 and v > 0 and v < height - 1:
            left = depth[p - 1]
            right = depth[p + 1]
            up = depth[p - width]
            down = depth[p + width]
            if (continuous(z, left, edge_fraction) and continuous(z, right, edge_fraction)
                    and continuous(z, up, edge_fraction) and continuous(z, down, edge_fraction)):
                du = unproject(u + 1, v, right, intrinsics) - unproject(u - 1, v, left, intrinsics)
                dv = unproject(u, v + 1, down, intrinsics) - unproject(u, v - 1, up, intrinsics)
                n = wp.cross(du, dv)
                length = wp.length(n)
                if length > 0.0:
                    n = n / length
                    if wp.dot(n, vertex) > 0.0:
                        n = -n
                    normal = n
    out_vertices[p] = vertex
    out_normals[p] = normal


@wp.kernel(enable_backward=False)
def point_to_plane_rows(
    source_vertices: wp.array(dtype=wp.vec3),
    source_normals: wp.array(dtype=wp.vec3),
    reference_vertices: wp.array(dtype=wp.vec3),
    reference_normals: wp.array(dtype=wp.vec3),
    reference_width: int,
    reference_height: int,
    reference_intrinsics: wp.vec4,
    reference_from_current: wp.array(dtype=wp.mat44),
    max_distance: float,
    min_normal_cos: float,
    huber_m: float,
    out_rows: wp.array(dtype=IcpRow),
):
    """Each source pixel's row (see the module docstring): weight 0 where the pixel has no normal, projects
    outside the reference or behind it, meets no reference normal, or lies further than max_distance from
    its match or at a normal angle whose cosine is below min_normal_cos."""
    p = wp.tid()
    row = IcpRow()
    n_source = source_normals[p]
    if wp.length_sq(n_source) > 0.0:
        transform = reference_from_current[0]
        q = wp.transform_point(transform, source_vertices[p])
        if q[2] > 0.0:
            u = int(wp.round(reference_intrinsics[0] * q[0] / q[2] + reference_intrinsics[2]))
            v = int(wp.round(reference_intrinsics[1] * q[1] / q[2] + reference_intrinsics[3]))
            if u >= 0 and u < reference_width and v >= 0 and v < reference_height:
                target = v * reference_width + u
                n = reference_normals[target]
                if wp.length_sq(n) > 0.0:
                    d = q - reference_vertices[target]
                    rotated_normal = wp.transform_vector(transform, n_source)
                    if wp.length(d) <= max_distance and wp.dot(rotated_normal, n) >= min_normal_cos:
                        r = wp.dot(n, d)
                        weight = float(1.0)
                        if wp.abs(r) > huber_m:
                            weight = huber_m / wp.abs(r)
                        j = wp.cross(q, n)
                        row = IcpRow(j[0], j[1], j[2], n[0], n[1], n[2], r, weight)
    out_rows[p] = row
