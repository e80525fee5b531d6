// Progress of a study on a terminal or in a log.
//
// On a terminal (StderrIsTerminal) one line is redrawn in place, at most ten times a second:
//   mystudy [##########..........] 50/100 50% 3.20/s ETA 0:16, 2 failed
// Elsewhere (a batch job's log) plain lines, one whenever another tenth of the trials is done or
// `interval_s` has passed since the last line, and one at the end:
//   mystudy: 50/100 trials (50%), 3.20/s, ETA 0:16, 2 failed
// Counts include trials resumed from the journal; rate and ETA use only the trials run now.
#pragma once

#include <chrono>
#include <mutex>
#include <ostream>
#include <string>

namespace fotune::studies {

// isatty(STDERR_FILENO).
bool StderrIsTerminal();

// "0:07", "12:34", "1:02:03" (rounded to seconds; "?" for negative or non-finite).
std::string FormatDuration(double seconds);

class Progress {
 public:
  // total: trials of this run's shard; done: those already finished (resumed). Nothing is shown
  // when `out` is null.
  Progress(std::string label, int total, int done, std::ostream* out, bool terminal,
           double interval_s = 30.0);
  // Thread-safe: one more trial finished (failed or not).
  void Tick(bool failed);
  // Final line (terminal: ends the redrawn line). Idempotent.
  void Finish();

  // The text of one report; exposed for tests.
  std::string Line(bool bar) const;

 private:
  double Elapsed() const;
  void Show(bool final);  // caller holds mutex_

  std::string label_;
  int total_, resumed_, done_, failed_ = 0;
  std::ostream* out_;
  bool terminal_;
  double interval_s_;
  std::chrono::steady_clock::time_point start_;
  double last_shown_s_;
  int last_tenth_ = 0;
  int last_printed_ = -1;  // done_ when the last plain line was written
  bool finished_ = false;
  mutable std::mutex mutex_;
};

}  // namespace fotune::studies
