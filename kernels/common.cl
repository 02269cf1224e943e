// Shared definitions. The host passes `-D PBRCL_FP64=1` for the float64 build, and the
// constants of compute::program::DEFINES (PBRCL_WEIGHT_*, RING_*) to every build.
#ifdef PBRCL_FP64
#pragma OPENCL EXTENSION cl_khr_fp64 : enable
typedef double real;
typedef double4 real4;
#else
typedef float real;
typedef float4 real4;
#endif
