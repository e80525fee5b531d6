#include "studies/engine/progress.h"

#include <fmt/format.h>
#include <unistd.h>

#include <cmath>

namespace fotune::studies {

bool StderrIsTerminal() { return ::isatty(STDERR_FILENO) == 1; }

std::string FormatDuration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0 || seconds > 1e9) return "?";
  const long s = std::lround(seconds);
  if (s >= 3600) return fmt::format("{}:{:02}:{:02}", s / 3600, (s / 60) % 60, s % 60);
  return fmt::format("{}:{:02}", s / 60, s % 60);
}

Progress::Progress(std::string label, int total, int done, std::ostream* out, bool terminal,
                   double interval_s)
    : label_(std::move(label)),
      total_(total),
      resumed_(done),
      done_(done),
      out_(out),
      terminal_(terminal),
      interval_s_(interval_s),
      start_(std::chrono::steady_clock::now()),
      last_shown_s_(terminal ? -1e300 : 0.0),  // plain lines: the first after a tenth or interval
      last_tenth_(total > 0 ? done * 10 / total : 10) {}

double Progress::Elapsed() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

std::string Progress::Line(bool bar) const {
  const double elapsed = Elapsed();
  const int ran = done_ - resumed_;
  const double rate = elapsed > 0 ? ran / elapsed : 0.0;
  const std::string eta = ran > 0 ? FormatDuration((total_ - done_) / rate) : "?";
  const int percent = total_ > 0 ? done_ * 100 / total_ : 100;
  const std::string failed = failed_ > 0 ? fmt::format(", {} failed", failed_) : "";
  const std::string per_second = fmt::format("{:.{}f}/s", rate,
                                             rate >= 100  ? 0
                                             : rate >= 10 ? 1
                                                          : 2);
  if (!bar) {
    return fmt::format("{}: {}/{} trials ({}%), {}, ETA {}{}", label_, done_, total_, percent,
                       per_second, done_ == total_ ? "0:00" : eta, failed);
  }
  constexpr int kWidth = 20;
  const int filled = total_ > 0 ? done_ * kWidth / total_ : kWidth;
  return fmt::format("{} [{}{}] {}/{} {}% {} ETA {}{}", label_, std::string(filled, '#'),
                     std::string(kWidth - filled, '.'), done_, total_, percent, per_second,
                     done_ == total_ ? "0:00" : eta, failed);
}

void Progress::Show(bool final) {
  if (out_ == nullptr) return;
  const double now = Elapsed();
  if (terminal_) {
    if (!final && now - last_shown_s_ < 0.1) return;
    *out_ << "\r" << Line(true) << "\x1b[K" << (final ? "\n" : "") << std::flush;
  } else {
    const int tenth = total_ > 0 ? done_ * 10 / total_ : 10;
    if (!final && tenth <= last_tenth_ && now - last_shown_s_ < interval_s_) return;
    if (final && done_ == last_printed_) return;  // the last line already says it
    *out_ << Line(false) << "\n" << std::flush;
    last_tenth_ = tenth;
    last_printed_ = done_;
  }
  last_shown_s_ = now;
}

void Progress::Tick(bool failed) {
  std::lock_guard lock(mutex_);
  ++done_;
  if (failed) ++failed_;
  Show(false);
}

void Progress::Finish() {
  std::lock_guard lock(mutex_);
  if (finished_) return;
  finished_ = true;
  Show(true);
}

}  // namespace fotune::studies
