// tcmpc-ibvs: the command-line front end. It parses, loads the configuration, wires the
// modules and maps failures to the exit codes of tcmpc/common/error.h (docs/cli.md).
#include "cli.h"

int main(int argc, char** argv) { return tcmpc::cli::runCommandLine(argc, argv, nullptr); }
