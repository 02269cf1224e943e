// Bench-only layout (bench::variants): vertex normals in one pass per vertex, each incident
// face's cross product computed on the fly from positions; the face list is a per-vertex
// CSR of the two other corners (uint2, in the face's winding), so no face-normal buffer is
// written or re-read. Built after ring.cl (add_face, store_normal).

// One pass: fan[k] = (b, c) for each face (i, b, c) around vertex i, rows by vf_offsets.
__kernel void vertex_normals_fan(__global const real4* restrict pos,
                                 __global const uint* restrict vf_offsets,
                                 __global const uint2* restrict fan,
                                 __global real4* restrict normals,
                                 const uint n,
                                 const uint weighting,
                                 const real min_cross)
{
    const uint i = get_global_id(0);
    if (i >= n) return;
    const real4 p = pos[i];
    real4 sum = (real4)(0);
    real magnitude = 0;
    const uint e = vf_offsets[i + 1];
    for (uint k = vf_offsets[i]; k < e; ++k) {
        const uint2 bc = fan[k];
        add_face(pos[bc.x] - p, pos[bc.y] - p, weighting, min_cross, &sum, &magnitude);
    }
    store_normal(normals, i, sum, magnitude);
}

