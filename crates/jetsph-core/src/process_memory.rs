//! What a process that runs simulations one after another asks of the C library's allocator.
//!
//! glibc's malloc gives a block of at least its mmap threshold (128 KiB to start) a mapping of
//! its own, returned to the system when the block is freed; but each such free raises the
//! threshold to the block's size (up to 32 MiB), so from a run's end on, the next run's large
//! arrays come from the heap arenas, and what a run frees there stays resident. A server that
//! runs jobs one after another, or a benchmark that repeats a case in one process, then holds
//! the largest run's memory and more: three runs of `bench-dambreak-2d` in one process peaked
//! at 491 bytes per particle against one run's 280. A fixed threshold keeps every large array
//! in its own mapping, so a run's peak is its own whichever runs came before (Linux's
//! `mallopt(3)`: setting `M_MMAP_THRESHOLD` turns the dynamic adjustment off).

/// The threshold: glibc's own starting value, below the smallest array of a case worth
/// measuring (a thousand particles' positions in 2D are 16 KB; 10,000 are 160 KB).
pub const LARGE_BLOCK_BYTES: i32 = 128 * 1024;

/// Fixes the allocator's mmap threshold at `LARGE_BLOCK_BYTES` (glibc only; elsewhere nothing
/// is asked). Call it once, at the start of `main`, before any thread allocates.
pub fn keep_large_blocks_mapped() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets an allocator parameter; it is called before other threads exist.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, LARGE_BLOCK_BYTES);
    }
}

/// Returns the free memory of the allocator's arenas to the system (glibc's `malloc_trim(3)`,
/// which since 2.8 releases every whole free page of every arena, not only the top of the
/// main heap; elsewhere nothing is asked). For the end of a run: what the run freed below the
/// mmap threshold (`LARGE_BLOCK_BYTES`) stays resident otherwise, and the next run of the
/// process allocates its own on top of it wherever the old blocks do not fit.
pub fn release_free_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: malloc_trim only returns free pages; it takes the arenas' locks itself.
    unsafe {
        libc::malloc_trim(0);
    }
}

// The tests are `tests/process_memory.rs`: they read the process's resident size, which the
// other unit tests' allocations on their threads would move.
