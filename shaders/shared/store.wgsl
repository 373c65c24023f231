// Shared by the stages that write payload (payload.wgsl, reduce.wgsl): each binds `payload_out`.

fn store_voxel(w: Words, o: u32) {
    payload_out[o] = w.a.x;
    payload_out[o + 1u] = w.a.y;
    payload_out[o + 2u] = w.a.z;
    payload_out[o + 3u] = w.b.x;
    payload_out[o + 4u] = w.b.y;
    payload_out[o + 5u] = w.b.z;
    payload_out[o + 6u] = w.c;
}
