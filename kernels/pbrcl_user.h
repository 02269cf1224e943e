// pbrcl user-kernel ABI, version 2 (docs/USER_KERNELS.md); ABI 1 kernels run unchanged.
//
// `#include "pbrcl_user.h"` at the top of a kernel file. The host binds every argument of the
// entry kernel by its NAME (it builds with -cl-kernel-arg-info), so the order is yours:
//
//   __global float4* positions        welded vertices (xyz, w = 1), relative to the mesh centre
//   __global float4* normals          unit vertex normals (xyz); w is the renderer's field slot
//   __global float*  field            the per-vertex scalar the renderer colours (starts at 0)
//   __global const float4* positions_prev, normals_prev   state at the start of this frame
//   __global const float*  field_prev                     (also what a NaN write restores)
//   __global const float4* rest_positions, rest_normals   state when the kernel was attached
//   __global const uint* ring_offsets, ring_neighbours    1-ring CSR, rows ascending
//   __global const uint* vf_offsets, vf_faces             vertex -> face CSR
//   __global const uint* faces                            3 welded indices a triangle
//   const uint vertex_count, face_count, frame            frame: 0 on the first frame
//   const float time, dt                                  seconds (headless: frame / 60)
//   __global float* smooth_weight     ABI 2: w_i in [0, 1] (1 at the start); the next Taubin
//                                     step moves vertex i by w_i * lambda (mu) * delta p_i.
//                                     NaN or outside [0, 1] stops the kernel (frame undone)
//   anything else: a parameter from the scene's `params = { name = value }`
//                  (float, int, uint or float4)
//
// One work-item per welded vertex, launched by the device chain in work groups of 64: the
// global size is vertex_count rounded up, so return when get_global_id(0) >= vertex_count.
// Write only vertex get_global_id(0) of positions/normals/field. Declare what you only read `const`:
// a buffer nobody writes needs no snapshot. Buffers you do not name are not allocated.
#ifndef PBRCL_USER_H
#define PBRCL_USER_H

#ifndef PBRCL_ABI
#define PBRCL_ABI 2
#endif
#if PBRCL_ABI < 1 || PBRCL_ABI > 2
#error "pbrcl_user.h is ABI 1-2 but the host speaks another PBRCL_ABI"
#endif

// The 1-ring of vertex i is ring_neighbours[PBRCL_RING_BEGIN(i) .. PBRCL_RING_END(i)).
#define PBRCL_RING_BEGIN(i) (ring_offsets[(i)])
#define PBRCL_RING_END(i) (ring_offsets[(i) + 1])
// The faces around vertex i are vf_faces[PBRCL_VF_BEGIN(i) .. PBRCL_VF_END(i)).
#define PBRCL_VF_BEGIN(i) (vf_offsets[(i)])
#define PBRCL_VF_END(i) (vf_offsets[(i) + 1])

#endif
