#include "util/atomic_file.h"

#include <fcntl.h>
#include <fmt/format.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <system_error>

namespace fotune::util {

namespace {

void CreateParent(const std::filesystem::path& path) {
  if (!path.has_parent_path()) return;
  std::error_code ec;
  std::filesystem::create_directories(path.parent_path(), ec);
  if (ec) {
    throw FileError(
        fmt::format("cannot create the directory of '{}': {}", path.string(), ec.message()));
  }
}

// Writes all of `content` to `fd`; false (errno set) on failure.
bool WriteAll(int fd, const std::string& content) {
  const char* data = content.data();
  size_t left = content.size();
  while (left > 0) {
    const ssize_t written = ::write(fd, data, left);
    if (written < 0) {
      if (errno == EINTR) continue;
      return false;
    }
    data += written;
    left -= static_cast<size_t>(written);
  }
  return true;
}

}  // namespace

void WriteFileAtomically(const std::filesystem::path& path, const std::string& content) {
  CreateParent(path);
  std::string temporary = path.string() + ".partial-XXXXXX";
  const int fd = ::mkostemp(temporary.data(), O_CLOEXEC);
  if (fd < 0) {
    throw FileError(fmt::format("cannot write '{}': {}", path.string(), std::strerror(errno)));
  }
  const auto fail = [&](const std::string& what, int error) {
    ::unlink(temporary.c_str());
    throw FileError(fmt::format("{} '{}': {}", what, path.string(), std::strerror(error)));
  };
  // mkostemp makes the file 0600; outputs are for the user and their tools, as before: 0644.
  const bool wrote = ::fchmod(fd, 0644) == 0 && WriteAll(fd, content);
  const int write_error = errno;
  if (::close(fd) != 0 && wrote) fail("writing", errno);
  if (!wrote) fail("writing", write_error);
  if (::rename(temporary.c_str(), path.c_str()) != 0) {
    const int error = errno;
    if (error == EISDIR || error == ENOTEMPTY || error == EEXIST) {
      ::unlink(temporary.c_str());
      throw FileError(fmt::format("cannot write '{}': it is a directory", path.string()));
    }
    fail("cannot write", error);
  }
}

std::filesystem::path MakeUniqueDirectory(const std::filesystem::path& parent,
                                          const std::string& prefix) {
  std::error_code ec;
  std::filesystem::create_directories(parent, ec);
  std::string name = (parent / (prefix + "XXXXXX")).string();
  if (ec || ::mkdtemp(name.data()) == nullptr) {
    throw FileError(fmt::format("cannot create a directory in '{}': {}", parent.string(),
                                ec ? ec.message() : std::strerror(errno)));
  }
  return name;
}

}  // namespace fotune::util
