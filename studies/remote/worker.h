// A worker's side of the remote-worker protocol (protocol.h): one loop for the trials of a study
// and for the tasks of a sequential one.
#pragma once

#include <optional>
#include <string>

#include "studies/engine/engine.h"
#include "studies/remote/transport.h"

namespace fotune::studies {

// A worker rank (transport.Rank() > 0): runs the trials rank 0 hands out (a sequential study: the
// tasks), on `threads` threads (>= 1) of a task arena of its own (the caller lets TBB run that
// many beside this thread, which only talks to rank 0), until none are left. Returns the trials
// (tasks) it ran, or nullopt when rank 0 cancelled (its error is reported there). Trial
// exceptions make failed records as in RunTrials, task exceptions failed results; any other error
// (a malformed reply, an error outside a trial) ends the job (Transport::Abort), since rank 0
// would wait for this rank forever. Returns or throws only once its threads are done with it.
std::optional<int> RunWorker(Transport& transport, const Study& study,
                             const std::string& fingerprint, int threads);

}  // namespace fotune::studies
