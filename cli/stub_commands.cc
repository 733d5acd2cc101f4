#include "cli/commands.h"

namespace sinew::cli {
void AddSynthCommand(CLI::App& app) {}
void AddDemoCommand(CLI::App& app) {}
void AddInfoCommand(CLI::App& app) {}
}  // namespace sinew::cli
