// UV-seam copies (interop only): the GL buffers hold render vertices, the first `welded` of
// them the welded positions the chain smooths, then one copy per extra UV of a position.
// After the chain each copy takes its welded position's new position and normal, so a seam
// never opens. source[e] < welded is the welded position of render vertex welded + e;
// reads and writes never overlap, so one pass is race-free.
__kernel void gather_seams(__global real4* pos,
                           __global real4* normals,
                           __global const uint* restrict source,
                           const uint welded,
                           const uint seams)
{
    const uint e = get_global_id(0);
    if (e >= seams) return;
    const uint s = source[e];
    pos[welded + e] = pos[s];
    normals[welded + e] = normals[s];
}
