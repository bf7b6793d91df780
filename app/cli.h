// The whole command line of tcmpc-ibvs as a function: main runs it once; a compare worker
// runs it for each of its jobs, in the same process.
#pragma once

namespace tcmpc::cli {

class EngineResources;  // engine.h

/// Parses argv (argv[0] the program), runs the subcommand and maps what it throws to an
/// exit code (failure.h), printing on stdout and stderr as the program does.
/// @param resources what simulate and replay take from outside (a compare worker's,
/// kept across its jobs); null: each run builds its own.
int runCommandLine(int argc, char** argv, EngineResources* resources);

/// `tcmpc-ibvs compare-worker` (compare/worker.h): reads jobs from stdin until its end (or
/// a stop signal), runs each with runCommandLine and its output in the job's log file, and
/// answers each on stdout. @return 0, or 130 when a signal stopped it.
int runWorker();

}  // namespace tcmpc::cli
