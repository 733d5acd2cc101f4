#pragma once
// Deterministic parallel loops: work is split into fixed index ranges, so results never depend
// on the thread count as long as each index writes only its own output.

#include <functional>

namespace sinew {

// Number of threads to use when a caller passes 0 ("all cores").
int DefaultThreadCount();
// Calls fn(i) for i in [begin, end) on up to `num_threads` threads (0: all cores).
void ParallelFor(int begin, int end, int num_threads, const std::function<void(int)>& fn);

}  // namespace sinew
