#pragma once
// Process-wide allocator settings for programs that handle video frames.

#include <malloc.h>

namespace geomr {

/// Keeps freed frame buffers in the process. glibc serves allocations above its mmap threshold
/// (128 KiB at start) with fresh mmap()s and trims freed heap memory back to the system, so every
/// 640 x 480 buffer of every frame costs page faults again: on the 2-core VMs this project runs
/// on, that tripled the conditioner's time per frame (11.7 ms against 4.7 ms). A program (never
/// the library) calls this once at start.
inline void tuneAllocatorForFrames() {
  mallopt(M_MMAP_THRESHOLD, 256 * 1024 * 1024);
  mallopt(M_TRIM_THRESHOLD, 1024 * 1024 * 1024);
}

}  // namespace geomr
