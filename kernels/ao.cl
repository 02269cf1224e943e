// Per-vertex ambient occlusion (src/compute/ao/): `rays` cosine-weighted rays from each
// vertex into the hemisphere of its normal, cast against the mesh's own triangles through a
// BVH built on the host (src/compute/ao/bvh.rs) and refit here when the positions change.
// AO = the fraction of rays that meet nothing within `distance`; the renderer multiplies it
// into the ambient/IBL term only, as it does the AO map. Float only (OpenCL C 1.2, no
// atomics): the positions are the GL buffers' float32 (relative to the mesh centre).
//
// The BVH: nodes in breadth-first order, so each level is a contiguous range and a node's two
// children are adjacent. link.y == 0: an inner node, children link.x and link.x + 1;
// link.y > 0: a leaf of triangles link.x .. link.x + link.y (tris, in leaf order).

// Deepest traversal the stack holds: the host's median split halves every node, so a BVH of
// fewer than 2^32 triangles is at most 33 levels deep (src/compute/ao/bvh.rs asserts it).
#define AO_STACK 64

// The sample sequence, mirrored in float64 by src/compute/ao/mirror.rs: a Hammersley point
// set ((k + 1/2) / rays, radical inverse of k) rotated per vertex (Cranley–Patterson) by a
// hash of the vertex index, so neighbours do not share their rays' directions.
uint ao_hash(uint x)
{
    x ^= x >> 16;
    x *= 0x7feb352du;
    x ^= x >> 15;
    x *= 0x846ca68bu;
    x ^= x >> 16;
    return x;
}

float ao_radical_inverse(uint k)
{
    k = (k << 16) | (k >> 16);
    k = ((k & 0x55555555u) << 1) | ((k & 0xAAAAAAAAu) >> 1);
    k = ((k & 0x33333333u) << 2) | ((k & 0xCCCCCCCCu) >> 2);
    k = ((k & 0x0F0F0F0Fu) << 4) | ((k & 0xF0F0F0F0u) >> 4);
    k = ((k & 0x00FF00FFu) << 8) | ((k & 0xFF00FF00u) >> 8);
    return (float)(k >> 8) * 0x1.0p-24f;
}

float ao_wrap(float x)
{
    return x >= 1.0f ? x - 1.0f : x;
}

// The slab test of Kay and Kajiya, its far distance widened by 1 + 2γ(3) (Ize 2013,
// "Robust BVH ray traversal") so rounding never culls a box its triangle is hit in.
bool ao_box(float3 o, float3 inv, float3 lo, float3 hi, float tmax)
{
    const float3 a = (lo - o) * inv;
    const float3 b = (hi - o) * inv;
    const float3 near = fmin(a, b);
    const float3 far = fmax(a, b);
    const float t0 = fmax(fmax(near.x, near.y), fmax(near.z, 0.0f));
    const float t1 = fmin(fmin(far.x, far.y), fmin(far.z, tmax)) * 1.00000024f;
    return t0 <= t1;
}

// Möller–Trumbore: does the ray meet the triangle at 0 < t < tmax?
bool ao_triangle(float3 o, float3 d, float3 p0, float3 p1, float3 p2, float tmax)
{
    const float3 e1 = p1 - p0;
    const float3 e2 = p2 - p0;
    const float3 q = cross(d, e2);
    const float det = dot(e1, q);
    if (det == 0.0f) return false;
    const float f = 1.0f / det;
    const float3 s = o - p0;
    const float u = f * dot(s, q);
    if (u < 0.0f || u > 1.0f) return false;
    const float3 r = cross(s, e1);
    const float v = f * dot(d, r);
    if (v < 0.0f || u + v > 1.0f) return false;
    const float t = f * dot(e2, r);
    return t > 0.0f && t < tmax;
}

// Any hit along o + t d, 0 < t < tmax, except triangles of vertex `self`.
bool ao_occluded(float3 o, float3 d, float tmax, uint self,
                 __global const float4* pos,
                 __global const uint4* tris,
                 __global const float4* node_lo,
                 __global const float4* node_hi,
                 __global const uint2* node_link)
{
    const float3 inv = (float3)(1.0f / d.x, 1.0f / d.y, 1.0f / d.z);
    uint stack[AO_STACK];
    uint sp = 0;
    stack[sp++] = 0;
    while (sp > 0) {
        const uint node = stack[--sp];
        if (!ao_box(o, inv, node_lo[node].xyz, node_hi[node].xyz, tmax)) continue;
        const uint2 link = node_link[node];
        if (link.y == 0) {
            stack[sp++] = link.x;
            stack[sp++] = link.x + 1;
            continue;
        }
        for (uint t = link.x; t < link.x + link.y; ++t) {
            const uint4 tri = tris[t];
            if (tri.x == self || tri.y == self || tri.z == self) continue;
            if (ao_triangle(o, d, pos[tri.x].xyz, pos[tri.y].xyz, pos[tri.z].xyz, tmax)) {
                return true;
            }
        }
    }
    return false;
}

// One work-item a vertex: ao[i] = unoccluded rays / rays, and normals[i].w = 1 − ao[i]
// (the occlusion: 0, what the normals kernels leave there, is "no AO" to pbr.frag).
__kernel void vertex_ao(__global const float4* pos,
                        __global float4* normals,
                        __global const uint4* tris,
                        __global const float4* node_lo,
                        __global const float4* node_hi,
                        __global const uint2* node_link,
                        const uint n,
                        const uint rays,
                        const float2 reach,  // (distance, bias)
                        __global float* ao)
{
    const float distance = reach.x;
    const float bias = reach.y;
    const uint i = get_global_id(0);
    if (i >= n) return;
    const float4 n4 = normals[i];
    const float3 nrm = n4.xyz;
    const float len = length(nrm);
    float open = (float)rays;
    if (len > 0.0f && isfinite(len)) {
        const float3 z = nrm / len;
        // The orthonormal basis of Duff et al. 2017 ("Building an orthonormal basis, revisited").
        const float sign = z.z >= 0.0f ? 1.0f : -1.0f;
        const float a = -1.0f / (sign + z.z);
        const float b = z.x * z.y * a;
        const float3 x = (float3)(1.0f + sign * z.x * z.x * a, sign * b, -sign * z.x);
        const float3 y = (float3)(b, sign + z.y * z.y * a, -z.y);
        const float3 o = pos[i].xyz + z * bias;
        const uint h = ao_hash(i);
        const float r1 = (float)(h >> 8) * 0x1.0p-24f;
        const float r2 = (float)(ao_hash(h) >> 8) * 0x1.0p-24f;
        open = 0.0f;
        for (uint k = 0; k < rays; ++k) {
            const float u1 = ao_wrap(((float)k + 0.5f) / (float)rays + r1);
            const float u2 = ao_wrap(ao_radical_inverse(k) + r2);
            const float r = sqrt(u1);
            const float phi = 6.28318530717958648f * u2;
            const float3 d = x * (r * cos(phi)) + y * (r * sin(phi)) + z * sqrt(fmax(1.0f - u1, 0.0f));
            if (!ao_occluded(o, d, distance, i, pos, tris, node_lo, node_hi, node_link)) {
                open += 1.0f;
            }
        }
    }
    const float v = rays > 0 ? open / (float)rays : 1.0f;
    ao[i] = v;
    normals[i] = (float4)(n4.xyz, 1.0f - v);
}

// The seam copies' occlusion from their welded position (after `vertex_ao`; the chain's own
// seam gather ran before it).
__kernel void ao_seams(__global float4* normals,
                       __global const uint* restrict source,
                       const uint welded,
                       const uint seams)
{
    const uint e = get_global_id(0);
    if (e >= seams) return;
    normals[welded + e].w = normals[source[e]].w;
}

// Refit of one BVH level [first, first + count) from the positions, the deepest level first
// (a node's children are one level down, so they are already refit).
__kernel void bvh_refit(__global const float4* pos,
                        __global const uint4* tris,
                        __global float4* node_lo,
                        __global float4* node_hi,
                        __global const uint2* node_link,
                        const uint first,
                        const uint count)
{
    const uint g = get_global_id(0);
    if (g >= count) return;
    const uint node = first + g;
    const uint2 link = node_link[node];
    float3 lo;
    float3 hi;
    if (link.y == 0) {
        lo = fmin(node_lo[link.x].xyz, node_lo[link.x + 1].xyz);
        hi = fmax(node_hi[link.x].xyz, node_hi[link.x + 1].xyz);
    } else {
        lo = (float3)(INFINITY);
        hi = (float3)(-INFINITY);
        for (uint t = link.x; t < link.x + link.y; ++t) {
            const uint4 tri = tris[t];
            const float3 p0 = pos[tri.x].xyz;
            const float3 p1 = pos[tri.y].xyz;
            const float3 p2 = pos[tri.z].xyz;
            lo = fmin(lo, fmin(p0, fmin(p1, p2)));
            hi = fmax(hi, fmax(p0, fmax(p1, p2)));
        }
    }
    node_lo[node] = (float4)(lo, 0.0f);
    node_hi[node] = (float4)(hi, 0.0f);
}
