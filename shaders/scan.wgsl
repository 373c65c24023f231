// Exclusive prefix sum of u32, in place, in blocks of 1024 (256 threads × 4 values). Each block's
// total goes to `sums`; the caller scans `sums` the same way and adds it back (add_block_offsets).
// Used for triangle×brick pair offsets and for brick slots, so slots follow brick order and pools
// are identical run to run (no atomic counter decides them).

struct ScanParams {
    n: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<uniform> sp: ScanParams;
@group(0) @binding(1) var<storage, read_write> data: array<u32>;
@group(0) @binding(2) var<storage, read_write> sums: array<u32>;


var<workgroup> partial: array<u32, SCAN_THREADS>;

@compute @workgroup_size(SCAN_THREADS)
fn scan_blocks(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) li: u32) {
    let block = wid.x + wid.y * ROW_GROUPS;
    if (block * BLOCK >= sp.n) {
        return;
    }
    let base = block * BLOCK + li * PER_THREAD;
    var v: array<u32, 4>;
    var run = 0u;
    for (var i = 0u; i < PER_THREAD; i++) {
        let j = base + i;
        var x = 0u;
        if (j < sp.n) {
            x = data[j];
        }
        v[i] = run;
        run += x;
    }
    partial[li] = run;
    workgroupBarrier();
    // Hillis–Steele inclusive scan over the 256 thread totals.
    for (var off = 1u; off < SCAN_THREADS; off <<= 1u) {
        var add = 0u;
        if (li >= off) {
            add = partial[li - off];
        }
        workgroupBarrier();
        partial[li] += add;
        workgroupBarrier();
    }
    let before = partial[li] - run;
    for (var i = 0u; i < PER_THREAD; i++) {
        let j = base + i;
        if (j < sp.n) {
            data[j] = v[i] + before;
        }
    }
    if (li == SCAN_THREADS - 1u) {
        sums[block] = partial[li];
    }
}

@compute @workgroup_size(SCAN_THREADS)
fn add_block_offsets(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) li: u32) {
    let block = wid.x + wid.y * ROW_GROUPS;
    if (block * BLOCK >= sp.n) {
        return;
    }
    let add = sums[block];
    for (var i = 0u; i < PER_THREAD; i++) {
        let j = block * BLOCK + li * PER_THREAD + i;
        if (j < sp.n) {
            data[j] += add;
        }
    }
}
