#pragma once
// Process-wide allocator settings, applied once at the start of every sinew program.

namespace sinew {

// glibc's malloc serves blocks above its mmap threshold (128 KiB at first, adapting upwards
// only as such blocks are freed) with fresh mappings and returns them on free, so a loop that
// allocates plate-sized images (a 720x1280 float plate is 3.7 MB) pays a page fault per 4 KiB
// on every iteration: the dot tracker spent more time in the kernel than in its own code. This
// fixes the threshold at 32 MiB (the most mallopt accepts) and keeps up to 512 MiB of freed
// memory for reuse. Larger blocks (the paper-scale matrices) are still mapped and unmapped. No
// effect outside glibc.
void ConfigureAllocator();

}  // namespace sinew
