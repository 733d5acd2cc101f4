// Commands whose libraries are not wired yet register nothing. When a command is implemented
// in its own cli/<name>_command.cc, delete its line here.
#include "cli/commands.h"

namespace sinew::cli {}  // namespace sinew::cli
