// Normals: face normals, then vertex normals as a gather over the vertex->face CSR.
// Deterministic (each vertex sums its faces in ascending order), no float atomics.

// Same constant as `reference::NORMAL_CANCELLATION`.
#define NORMAL_CANCELLATION 1e-5

// (b - a) x (c - a): length twice the area, zero for a degenerate face.
__kernel void face_normals(__global const real4* restrict pos,
                           __global const uint* restrict tris,
                           __global real4* restrict face_n,
                           const uint nf)
{
    const uint f = get_global_id(0);
    if (f >= nf) return;
    const real4 a = pos[tris[3 * f]];
    const real4 b = pos[tris[3 * f + 1]];
    const real4 c = pos[tris[3 * f + 2]];
    const real4 u = b - a, v = c - a;
    face_n[f] = (real4)(u.y * v.z - u.z * v.y, u.z * v.x - u.x * v.z, u.x * v.y - u.y * v.x, 0);
}

// Interior angle at corner `v` of face `f` (for angle weighting); 0 when degenerate.
static real corner_angle(__global const real4* pos, __global const uint* tris, uint f, uint v)
{
    const uint t0 = tris[3 * f], t1 = tris[3 * f + 1], t2 = tris[3 * f + 2];
    uint a = t0, b = t1, c = t2;
    if (v == t1) { a = t1; b = t2; c = t0; }
    else if (v == t2) { a = t2; b = t0; c = t1; }
    const real4 e1 = pos[b] - pos[a], e2 = pos[c] - pos[a];
    const real l1 = sqrt(e1.x * e1.x + e1.y * e1.y + e1.z * e1.z);
    const real l2 = sqrt(e2.x * e2.x + e2.y * e2.y + e2.z * e2.z);
    if (l1 == (real)0 || l2 == (real)0) return 0;
    const real c0 = (e1.x * e2.x + e1.y * e2.y + e1.z * e2.z) / (l1 * l2);
    return acos(clamp(c0, (real)-1, (real)1));
}

// min_cross: faces with |(b-a)x(c-a)| <= min_cross (1e-12 diagonal^2) are skipped.
// weighting: PBRCL_WEIGHT_AREA (sum of raw cross products), PBRCL_WEIGHT_UNIFORM (unit face
// normals), PBRCL_WEIGHT_ANGLE (unit face normals times the corner angle); -D defines. A vertex whose sum is zero keeps
// the normal it had, so no NaN ever reaches the buffer.
__kernel void vertex_normals(__global const real4* restrict face_n,
                             __global const uint* restrict vf_offsets,
                             __global const uint* restrict vf_faces,
                             __global const real4* restrict pos,
                             __global const uint* restrict tris,
                             __global real4* restrict normals,
                             const uint n,
                             const uint weighting,
                             const real min_cross)
{
    const uint i = get_global_id(0);
    if (i >= n) return;
    real4 sum = (real4)(0);
    real magnitude = 0;
    for (uint k = vf_offsets[i]; k < vf_offsets[i + 1]; ++k) {
        const uint f = vf_faces[k];
        const real4 fn = face_n[f];
        const real len = sqrt(fn.x * fn.x + fn.y * fn.y + fn.z * fn.z);
        if (len <= min_cross) continue;   // degenerate at float32's resolution of the mesh
        if (weighting == PBRCL_WEIGHT_AREA) {
            sum += fn;
            magnitude += len;
        } else {
            real w = (real)1 / len;
            if (weighting == PBRCL_WEIGHT_ANGLE) w *= corner_angle(pos, tris, f, i);
            sum += w * fn;
            magnitude += w * len;
        }
    }
    // Faces that cancel (duplicates of opposite winding) leave rounding noise: keep the old normal.
    const real len = sqrt(sum.x * sum.x + sum.y * sum.y + sum.z * sum.z);
    if (len > (real)NORMAL_CANCELLATION * magnitude && isfinite(len)) normals[i] = sum / len;
}
