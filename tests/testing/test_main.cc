// Seeded GoogleTest main: quiet progress, fixed seeds come from each test's own Random(seed).
#include <gtest/gtest.h>

#include "core/allocator.h"
#include "core/logging.h"
#include "core/progress.h"

int main(int argc, char** argv) {
  sinew::ConfigureAllocator();
  ::testing::InitGoogleTest(&argc, argv);
  ::testing::GTEST_FLAG(random_seed) = 1;
  sinew::Progress::SetEnabled(false);
  sinew::SetLogLevel(sinew::LogLevel::kWarning);
  return RUN_ALL_TESTS();
}
