#pragma once
// Process-wide malloc policy for the hot loops (glibc's mallopt): keep freed memory in the
// process and grow arenas in large steps, so a loop that allocates and frees per frame or per
// episode does not hand pages back to the kernel and fault them in again. It changes no
// result, only system calls and page faults; set once, only ever raised.

namespace cg {

/// Sets, once per process: blocks below 32 MiB come from the heap (M_MMAP_THRESHOLD), up to
/// 64 MiB free at a heap's top stays there (M_TRIM_THRESHOLD), and a heap grows by 64 MiB of
/// address space at a time (M_TOP_PAD; pages are still only backed when touched). Why, with
/// the measurements: render/canvas.cpp (llvmpipe's per-frame binning data) and
/// sim/episode.cpp (run_episodes' worker threads).
void keep_freed_memory();

}  // namespace cg
