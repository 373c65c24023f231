// Shared by the stages that write payload (payload.wgsl, reduce.wgsl): each binds `payload_out`.

fn store_voxel(w: Words, o: u32) {
    payload_out_store(o, w.a.x);
    payload_out_store(o + 1u, w.a.y);
    payload_out_store(o + 2u, w.a.z);
    payload_out_store(o + 3u, w.b.x);
    payload_out_store(o + 4u, w.b.y);
    payload_out_store(o + 5u, w.b.z);
    payload_out_store(o + 6u, w.c);
}
