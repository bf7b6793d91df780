// rosbag2's sqlite3 storage through Debian's libsqlite3: the topics table (name, type,
// serialization_format) and the messages table (topic_id, timestamp, data), read in row
// order (the order the recorder inserted them), one row per next().
#include <sqlite3.h>

#include <algorithm>
#include <map>

#include "ros2_storage.h"
#include "tcmpc/replay/source.h"

namespace tcmpc::replay {
namespace {

class Db3Storage : public Ros2Storage {
 public:
  explicit Db3Storage(const std::string& path) : path_(path) {
    // Read-only and immutable: nothing written beside the file (no journal, no lock).
    const std::string uri = "file:" + path + "?mode=ro&immutable=1";
    if (sqlite3_open_v2(uri.c_str(), &db_, SQLITE_OPEN_READONLY | SQLITE_OPEN_URI, nullptr) !=
        SQLITE_OK) {
      const std::string why = db_ ? sqlite3_errmsg(db_) : "out of memory";
      sqlite3_close(db_);
      throw InputError(path + ": cannot open as sqlite3 (" + why + ")");
    }
    // A file cut short (a recording that was killed) is shorter than its header says;
    // SQLite then calls it corrupt before reading anything, unless the schema is
    // "writable". Harmless here (the file is read-only): the rows before the cut read, and
    // the first one past it fails (next() says so).
    sqlite3_exec(db_, "PRAGMA writable_schema=ON", nullptr, nullptr, nullptr);
    try {
      readTopics();
    } catch (...) {
      sqlite3_close(db_);
      throw;
    }
  }
  ~Db3Storage() override {
    sqlite3_finalize(rows_);
    sqlite3_close(db_);
  }

  const std::vector<Ros2Topic>& topics() const override { return topics_; }

  void select(const std::string& topic) override {
    sqlite3_finalize(rows_);
    rows_ = nullptr;
    done_ = false;
    const auto it = ids_.find(topic);
    if (it == ids_.end()) {
      done_ = true;
      return;
    }
    rows_ = prepare("SELECT timestamp, data FROM messages WHERE topic_id = ? ORDER BY id");
    if (rows_) sqlite3_bind_int64(rows_, 1, it->second);
  }

  Next next(Ros2Message* m, std::string* why) override {
    if (done_) return Next::kEnd;
    if (!rows_) return cut("cannot query the messages table: " + error(), why);
    const int rc = sqlite3_step(rows_);
    if (rc == SQLITE_DONE) {
      done_ = true;
      return Next::kEnd;
    }
    if (rc != SQLITE_ROW) return cut("the messages table cannot be read further: " + error(), why);
    m->log_time_ns = static_cast<std::uint64_t>(sqlite3_column_int64(rows_, 0));
    m->data = static_cast<const std::uint8_t*>(sqlite3_column_blob(rows_, 1));
    m->size = static_cast<std::size_t>(sqlite3_column_bytes(rows_, 1));
    return Next::kMessage;
  }

  std::string describe() const override { return "sqlite3"; }

 private:
  Next cut(const std::string& what, std::string* why) {
    done_ = true;
    *why = what;
    return Next::kCut;
  }
  std::string error() const { return sqlite3_errmsg(db_); }

  sqlite3_stmt* prepare(const char* sql) {
    sqlite3_stmt* s = nullptr;
    if (sqlite3_prepare_v2(db_, sql, -1, &s, nullptr) != SQLITE_OK) {
      sqlite3_finalize(s);
      return nullptr;
    }
    return s;
  }

  void readTopics() {
    sqlite3_stmt* s = prepare("SELECT id, name, type, serialization_format FROM topics");
    if (!s)
      throw InputError(path_ + ": not a rosbag2 sqlite3 file (no topics table: " + error() + ")");
    std::map<std::string, Ros2Topic> by_name;
    int rc = 0;
    while ((rc = sqlite3_step(s)) == SQLITE_ROW) {
      const auto text = [&](int col) {
        const unsigned char* t = sqlite3_column_text(s, col);
        return t ? std::string(reinterpret_cast<const char*>(t)) : std::string();
      };
      Ros2Topic t{text(1), text(2), text(3), 0};
      ids_[t.name] = sqlite3_column_int64(s, 0);
      by_name[t.name] = std::move(t);
    }
    sqlite3_finalize(s);
    if (rc != SQLITE_DONE)
      throw InputError(path_ + ": the topics table cannot be read (" + error() + ")");
    // The counts; a damaged messages table leaves them 0 (reading it says where it breaks).
    if (sqlite3_stmt* c = prepare("SELECT topic_id, COUNT(*) FROM messages GROUP BY topic_id")) {
      std::map<sqlite3_int64, std::uint64_t> n;
      while (sqlite3_step(c) == SQLITE_ROW)
        n[sqlite3_column_int64(c, 0)] = static_cast<std::uint64_t>(sqlite3_column_int64(c, 1));
      sqlite3_finalize(c);
      for (auto& [name, t] : by_name) t.count = n[ids_[name]];
    }
    for (auto& [name, t] : by_name) topics_.push_back(std::move(t));
  }

  std::string path_;
  sqlite3* db_{nullptr};
  sqlite3_stmt* rows_{nullptr};
  bool done_{false};
  std::map<std::string, sqlite3_int64> ids_;
  std::vector<Ros2Topic> topics_;
};

}  // namespace

std::unique_ptr<Ros2Storage> openDb3(const std::string& path) {
  return std::make_unique<Db3Storage>(path);
}

}  // namespace tcmpc::replay
