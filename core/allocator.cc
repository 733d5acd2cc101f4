#include "core/allocator.h"

#include <cstdlib>  // defines __GLIBC__ on glibc
#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace sinew {

void ConfigureAllocator() {
#if defined(__GLIBC__)
  // 32 MiB is the largest threshold mallopt accepts on 64-bit glibc.
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 512 << 20);
#endif
}

}  // namespace sinew
