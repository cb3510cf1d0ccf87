//! What the process asks of the allocator (`jetsph_core::process_memory`), checked by the
//! process's resident size. In a test binary of its own, and in one test, so that no other
//! test's allocations move the resident size between two readings.

#![cfg(all(target_os = "linux", target_env = "gnu"))]

use jetsph_core::process_memory::{keep_large_blocks_mapped, release_free_memory};

fn resident_bytes() -> u64 {
    let status = std::fs::read_to_string("/proc/self/statm").unwrap();
    let pages: u64 = status.split_whitespace().nth(1).unwrap().parse().unwrap();
    pages * 4096
}

/// Allocates and touches `bytes`, frees them, and returns the resident size with them and
/// after them.
fn resident_with_and_after(bytes: usize) -> (u64, u64) {
    let block = std::hint::black_box(vec![1u8; bytes]);
    let with = resident_bytes();
    drop(block);
    (with, resident_bytes())
}

#[test]
fn what_a_run_frees_leaves_the_process() {
    keep_large_blocks_mapped();

    // Large arrays, whatever was freed before: without the fixed threshold, freeing this
    // (mapped) block would raise the threshold to 24 MiB and put the next block, 16 MiB, in an
    // arena, where freeing it returns nothing to the system.
    resident_with_and_after(24 << 20);
    let size = 16 << 20;
    let (with, after) = resident_with_and_after(size);
    assert!(
        after + (size as u64) / 2 < with,
        "freed 16 MiB, resident {with} -> {after} bytes"
    );

    // Small blocks, once released: 16 MiB in blocks below the mmap threshold, from an arena,
    // with a small block after them that stays, so that the freed ones are not at the top of
    // their heap and freeing them returns nothing by itself.
    let blocks: Vec<Vec<u8>> = (0..256)
        .map(|k| std::hint::black_box(vec![k as u8 | 1; 64 << 10]))
        .collect();
    let last = std::hint::black_box(vec![1u8; 64]);
    let with = resident_bytes();
    drop(blocks);
    release_free_memory();
    let after = resident_bytes();
    assert!(
        after + (8 << 20) < with,
        "freed 16 MiB of small blocks, resident {with} -> {after} bytes"
    );
    drop(last);
}
