#include "tcmpc/compare/worker.h"

#include <unistd.h>

#include <cerrno>
#include <stdexcept>
#include <utility>

#include "tcmpc/compare/config.h"

namespace tcmpc::compare {

std::string encodeRequest(const WorkerRequest& r) {
  std::string s;
  const auto field = [&](const std::string& f) {
    if (f.empty() || f.find('\0') != std::string::npos)
      throw CompareConfigError("compare: a run's command line has an empty argument or a NUL "
                               "character: '" + f + "'");
    s += f;
    s += '\0';
  };
  field(std::to_string(r.index));
  field(r.log);
  for (const auto& a : r.argv) field(a);
  s += '\0';
  return s;
}

namespace {

/// One byte from fd; false at end of input. Retries reads a signal interrupted.
bool readByte(int fd, char* c) {
  for (;;) {
    const ssize_t n = ::read(fd, c, 1);
    if (n == 1) return true;
    if (n == 0) return false;
    if (errno != EINTR) throw std::runtime_error("compare-worker: cannot read its jobs");
  }
}

}  // namespace

std::optional<WorkerRequest> readRequest(int fd) {
  std::vector<std::string> fields;
  std::string cur;
  char c = 0;
  for (;;) {
    if (!readByte(fd, &c)) {
      if (fields.empty() && cur.empty()) return std::nullopt;
      throw std::runtime_error("compare-worker: its input ended inside a job");
    }
    if (c != '\0') {
      cur += c;
      continue;
    }
    if (cur.empty()) break;  // the empty field that ends a request
    fields.push_back(std::move(cur));
    cur.clear();
  }
  if (fields.size() < 3)
    throw std::runtime_error("compare-worker: a job needs an index, a log file and a command");
  WorkerRequest r;
  try {
    size_t used = 0;
    r.index = std::stoi(fields[0], &used);
    if (used != fields[0].size()) throw std::invalid_argument("trailing characters");
  } catch (const std::logic_error&) {
    throw std::runtime_error("compare-worker: a job's index is not a number: " + fields[0]);
  }
  r.log = fields[1];
  r.argv.assign(fields.begin() + 2, fields.end());
  return r;
}

std::string encodeResult(int index, int code) {
  return std::to_string(index) + " " + std::to_string(code) + "\n";
}

std::vector<std::pair<int, int>> takeResults(std::string& buffer) {
  std::vector<std::pair<int, int>> out;
  size_t start = 0;
  for (size_t nl = buffer.find('\n'); nl != std::string::npos; nl = buffer.find('\n', start)) {
    const std::string line = buffer.substr(start, nl - start);
    start = nl + 1;
    const size_t sp = line.find(' ');
    try {
      size_t a = 0, b = 0;
      if (sp == std::string::npos) throw std::invalid_argument("no space");
      const int index = std::stoi(line.substr(0, sp), &a);
      const int code = std::stoi(line.substr(sp + 1), &b);
      if (a != sp || b != line.size() - sp - 1) throw std::invalid_argument("trailing");
      out.emplace_back(index, code);
    } catch (const std::logic_error&) {
      throw std::runtime_error("compare: a worker answered '" + line + "', not '<run> <code>'");
    }
  }
  buffer.erase(0, start);
  return out;
}

}  // namespace tcmpc::compare
