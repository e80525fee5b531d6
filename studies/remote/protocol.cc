#include "studies/remote/protocol.h"

#include <fmt/format.h>

#include <cstdint>
#include <cstdio>
#include <cstring>
#include <stdexcept>

namespace fotune::studies::remote {

std::string FormatRequest(int want, bool final, int threads, std::vector<std::string>& pending) {
  std::string message = fmt::format("{} {} {}\n", want, final ? 1 : 0, threads);
  for (const std::string& line : pending) {
    message += line;
    message += '\n';
  }
  pending.clear();
  return message;
}

RequestHead ParseRequest(std::string_view bytes, int source, const char* what,
                         const std::function<void(std::string_view)>& line) {
  RequestHead head;
  head.bytes = bytes.size();
  size_t eol = bytes.find('\n');
  if (eol == std::string_view::npos ||
      std::sscanf(std::string(bytes.substr(0, eol)).c_str(), "%d %d %d", &head.want, &head.final,
                  &head.threads) != 3 ||
      head.threads < 1) {
    throw std::invalid_argument(fmt::format("rank {} sent a malformed request", source));
  }
  for (size_t begin = eol + 1; begin < bytes.size(); begin = eol + 1) {
    eol = bytes.find('\n', begin);
    if (eol == std::string_view::npos) {
      throw std::invalid_argument(fmt::format("rank {} sent a torn {}", source, what));
    }
    line(bytes.substr(begin, eol - begin));
  }
  return head;
}

std::string FormatIndexReply(const std::vector<int>& reply) {
  return std::string(reinterpret_cast<const char*>(reply.data()), reply.size() * sizeof(int));
}

std::vector<int> ParseIndexReply(std::string_view bytes) {
  if (bytes.empty() || bytes.size() % sizeof(int) != 0) {
    throw std::invalid_argument("rank 0 sent an empty reply");
  }
  std::vector<int> reply(bytes.size() / sizeof(int));
  std::memcpy(reply.data(), bytes.data(), bytes.size());
  return reply;
}

TaskReply ParseTaskReply(std::string_view bytes) {
  size_t eol = bytes.find('\n');
  if (eol == std::string_view::npos || eol == 0) {
    throw std::invalid_argument("rank 0 sent a malformed task message");
  }
  TaskReply reply;
  reply.flags = bytes[0] - '0';
  for (size_t begin = eol + 1; begin < bytes.size(); begin = eol + 1) {
    eol = bytes.find('\n', begin);
    if (eol == std::string_view::npos) throw std::invalid_argument("rank 0 sent a torn task line");
    reply.lines.emplace_back(bytes.substr(begin, eol - begin));
  }
  return reply;
}

std::chrono::microseconds QuarterOf(double mean_s) {
  return std::chrono::microseconds(
      static_cast<int64_t>(std::clamp(mean_s / 4, 500e-6, 20e-3) * 1e6));
}

}  // namespace fotune::studies::remote
