// sinew: the one binary. Each subcommand is a thin wrapper over a library call.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <exception>

#include "cli/commands.h"
#include "core/allocator.h"
#include "core/error.h"
#include "core/logging.h"
#include "core/progress.h"

int main(int argc, char** argv) {
  sinew::ConfigureAllocator();
  CLI::App app{"sinew: facial performance capture onto an anatomically parameterised face"};
  app.set_version_flag("--version", std::string("sinew ") + SINEW_VERSION);
  app.require_subcommand(1);
  std::string log_level = "info";
  bool quiet = false;
  app.add_option("--log-level", log_level, "debug|info|warning|error|silent")
      ->capture_default_str();
  app.add_flag("-q,--quiet", quiet, "no progress lines on stderr");
  app.parse_complete_callback([&] {
    sinew::SetLogLevel(sinew::LogLevelFromString(log_level));
    sinew::Progress::SetEnabled(!quiet);
  });
  sinew::cli::AddAllCommands(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  } catch (const sinew::InputError& e) {
    std::fprintf(stderr, "sinew: error: %s\n", e.what());
    return 2;
  } catch (const sinew::cli::ExitCode& e) {
    return e.code;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "sinew: internal error: %s\n", e.what());
    return 3;
  }
  return 0;
}
