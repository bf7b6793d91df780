// MCAP files written to the published specification (major version 0): the file mapped
// read-only, records parsed with bounds checks, chunks decompressed with Debian's libzstd
// and liblz4 (streaming, so that a chunk cut short still gives the records before the cut).
#include <fcntl.h>
#include <lz4frame.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zstd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <map>
#include <set>

#include "ros2_storage.h"
#include "tcmpc/replay/source.h"

namespace tcmpc::replay {
namespace {

constexpr std::uint8_t kMagic[8] = {0x89, 'M', 'C', 'A', 'P', '0', '\r', '\n'};
constexpr std::size_t kRecordHead = 9;  // opcode (1) + content length (8)
constexpr std::size_t kFooterBody = 20;
// Opcodes of the records we read.
constexpr std::uint8_t kFooter = 0x02, kSchema = 0x03, kChannel = 0x04, kMessage = 0x05,
                       kChunk = 0x06, kChunkIndex = 0x08, kStatistics = 0x0B, kDataEnd = 0x0F;
// A chunk that claims more than this uncompressed is not one a camera bag writes.
constexpr std::uint64_t kMaxChunk = std::uint64_t{1} << 32;

/// Little-endian fields of one record's content, every read bounds-checked: past the end,
/// ok becomes false and the reads give zeros.
class Fields {
 public:
  Fields(const std::uint8_t* p, std::size_t n) : p_(p), n_(n) {}
  template <class T>
  T num() {
    if (!take(sizeof(T))) return T{};
    T v{};
    for (std::size_t k = 0; k < sizeof(T); ++k)
      v = static_cast<T>(v | static_cast<T>(static_cast<T>(p_[i_ - sizeof(T) + k]) << (8 * k)));
    return v;
  }
  std::string str() {
    const auto len = num<std::uint32_t>();
    if (!take(len)) return {};
    return std::string(reinterpret_cast<const char*>(p_ + i_ - len), len);
  }
  /// Skips a uint32 byte-length prefixed field (maps, arrays).
  void skipPrefixed() { take(num<std::uint32_t>()); }
  const std::uint8_t* here() const { return p_ + i_; }
  std::size_t left() const { return n_ - i_; }
  bool take(std::uint64_t k) {
    if (!ok_ || k > n_ - i_) return ok_ = false;
    i_ += static_cast<std::size_t>(k);
    return true;
  }
  bool ok() const { return ok_; }

 private:
  const std::uint8_t* p_;
  std::size_t n_;
  std::size_t i_{0};
  bool ok_{true};
};

/// One record of a buffer at *pos: false when fewer bytes are left than it needs (*cut
/// true when some are: a record cut short).
bool recordAt(const std::uint8_t* buf, std::size_t size, std::size_t* pos, std::uint8_t* op,
              Fields* body, bool* cut) {
  *cut = false;
  if (*pos >= size) return false;
  if (size - *pos < kRecordHead) return *cut = true, false;
  Fields head(buf + *pos, kRecordHead);
  *op = head.num<std::uint8_t>();
  const auto len = head.num<std::uint64_t>();
  if (len > size - *pos - kRecordHead) return *cut = true, false;
  *body = Fields(buf + *pos + kRecordHead, static_cast<std::size_t>(len));
  *pos += kRecordHead + static_cast<std::size_t>(len);
  return true;
}

/// The file, mapped read-only for the storage's life.
class Mapped {
 public:
  explicit Mapped(const std::string& path) {
    const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) throw InputError(path + ": cannot open (" + std::strerror(errno) + ")");
    struct stat st {};
    if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
      ::close(fd);
      throw InputError(path + ": not a regular file");
    }
    size_ = static_cast<std::size_t>(st.st_size);
    if (size_ > 0) {
      void* p = ::mmap(nullptr, size_, PROT_READ, MAP_PRIVATE, fd, 0);
      if (p == MAP_FAILED) {
        ::close(fd);
        throw InputError(path + ": cannot map (" + std::strerror(errno) + ")");
      }
      data_ = static_cast<const std::uint8_t*>(p);
      ::madvise(p, size_, MADV_SEQUENTIAL);
    }
    ::close(fd);
  }
  ~Mapped() {
    if (data_) ::munmap(const_cast<std::uint8_t*>(data_), size_);
  }
  Mapped(const Mapped&) = delete;
  Mapped& operator=(const Mapped&) = delete;
  const std::uint8_t* data() const { return data_; }
  std::size_t size() const { return size_; }

 private:
  const std::uint8_t* data_{nullptr};
  std::size_t size_{0};
};

/// Decompresses `n` bytes of `compression` into *out (at most `expect` bytes). Streaming:
/// input cut short gives what it holds. "" when all of it decompressed, else why not.
std::string decompress(const std::string& compression, const std::uint8_t* src, std::size_t n,
                       std::uint64_t expect, std::vector<std::uint8_t>* out) {
  if (expect > kMaxChunk) return "a chunk claims " + std::to_string(expect) + " bytes";
  out->resize(static_cast<std::size_t>(expect));
  std::size_t produced = 0;
  std::string why;
  if (compression == "zstd") {
    ZSTD_DStream* z = ZSTD_createDStream();
    ZSTD_inBuffer in{src, n, 0};
    ZSTD_outBuffer o{out->data(), out->size(), 0};
    while (in.pos < in.size && o.pos < o.size) {
      const std::size_t r = ZSTD_decompressStream(z, &o, &in);
      if (ZSTD_isError(r)) {
        why = std::string("zstd: ") + ZSTD_getErrorName(r);
        break;
      }
      if (r == 0) break;  // the frame is complete
    }
    produced = o.pos;
    ZSTD_freeDStream(z);
  } else if (compression == "lz4") {
    LZ4F_dctx* ctx = nullptr;
    if (LZ4F_isError(LZ4F_createDecompressionContext(&ctx, LZ4F_VERSION)))
      return "lz4: no decompression context";
    std::size_t in_pos = 0;
    while (in_pos < n && produced < out->size()) {
      std::size_t dst = out->size() - produced, srcn = n - in_pos;
      const std::size_t r = LZ4F_decompress(ctx, out->data() + produced, &dst, src + in_pos, &srcn,
                                            nullptr);
      if (LZ4F_isError(r)) {
        why = std::string("lz4: ") + LZ4F_getErrorName(r);
        break;
      }
      produced += dst;
      in_pos += srcn;
      if (r == 0 || (dst == 0 && srcn == 0)) break;
    }
    LZ4F_freeDecompressionContext(ctx);
  } else {
    return "chunk compression '" + compression + "' is not read (zstd, lz4 or none)";
  }
  out->resize(produced);
  if (why.empty() && produced < expect)
    why = "the chunk gives " + std::to_string(produced) + " of its " + std::to_string(expect) +
          " bytes";
  return why;
}

struct Channel {
  std::string topic;
  std::uint16_t schema{0};
  std::string encoding;
};

struct ChunkRef {
  std::uint64_t start_time{0};
  std::uint64_t offset{0};
  std::set<std::uint16_t> channels;  // empty: not indexed by channel
};

class McapStorage : public Ros2Storage {
 public:
  explicit McapStorage(const std::string& path) : path_(path), file_(path) {
    const std::uint8_t* d = file_.data();
    if (file_.size() < sizeof kMagic || std::memcmp(d, kMagic, sizeof kMagic) != 0)
      throw InputError(path + ": not an MCAP file (no MCAP magic at its start)");
    readSummary();
    if (!indexed_ || counts_.empty()) scanAll();
    buildTopics();
  }

  const std::vector<Ros2Topic>& topics() const override { return topics_; }

  void select(const std::string& topic) override {
    selected_.clear();
    for (const auto& [id, c] : channels_)
      if (c.topic == topic) selected_.insert(id);
    chunks_todo_.clear();
    for (const ChunkRef& c : chunks_) {
      bool wanted = c.channels.empty();
      for (auto id : c.channels) wanted = wanted || selected_.count(id) > 0;
      if (wanted) chunks_todo_.push_back(c.offset);
    }
    next_chunk_ = 0;
    pos_ = sizeof kMagic;
    in_chunk_ = false;
    done_ = false;
  }

  Next next(Ros2Message* m, std::string* why) override {
    while (!done_) {
      if (in_chunk_) {
        if (fromChunk(m)) return Next::kMessage;
        in_chunk_ = false;
        if (!chunk_why_.empty()) return cut(chunk_why_, why);
        continue;
      }
      const Next n = indexed_ ? nextChunkIndexed(why) : nextLinear(m, why);
      if (n != Next::kMessage || !in_chunk_) return n;
    }
    return Next::kEnd;
  }

  std::string describe() const override {
    return "MCAP, " + (compression_.empty() ? std::string("uncompressed") : compression_) +
           " chunks, " + (indexed_ ? "indexed" : "no index: scanned");
  }

 private:
  Next cut(const std::string& what, std::string* why) {
    done_ = true;
    *why = what;
    return Next::kCut;
  }

  /// The footer, then the summary's channels, statistics and chunk indexes (when there is
  /// a summary at all). Anything inconsistent: no summary (the linear scan reads the file).
  void readSummary() {
    const std::size_t n = file_.size();
    const std::uint8_t* d = file_.data();
    const std::size_t tail = sizeof kMagic + kRecordHead + kFooterBody;
    if (n < sizeof kMagic + tail || std::memcmp(d + n - sizeof kMagic, kMagic, sizeof kMagic))
      return;
    Fields footer(d + n - tail, kRecordHead + kFooterBody);
    if (footer.num<std::uint8_t>() != kFooter || footer.num<std::uint64_t>() != kFooterBody) return;
    const auto start = footer.num<std::uint64_t>();
    if (start < sizeof kMagic || start >= n - tail) return;
    std::size_t pos = static_cast<std::size_t>(start);
    std::uint8_t op = 0;
    Fields body(nullptr, 0);
    bool cut = false;
    std::map<std::uint16_t, Channel> channels;
    std::vector<ChunkRef> chunks;
    std::map<std::uint16_t, std::uint64_t> counts;
    while (recordAt(d, n - tail, &pos, &op, &body, &cut)) {
      if (op == kSchema || op == kChannel) {
        if (!define(op, &body, &channels)) return;
      } else if (op == kChunkIndex) {
        ChunkRef c;
        c.start_time = body.num<std::uint64_t>();
        body.num<std::uint64_t>();  // end time
        c.offset = body.num<std::uint64_t>();
        body.num<std::uint64_t>();  // chunk length
        const auto map_len = body.num<std::uint32_t>();
        for (std::uint32_t k = 0; k + 10 <= map_len && body.ok(); k += 10) {
          c.channels.insert(body.num<std::uint16_t>());
          body.num<std::uint64_t>();
        }
        body.num<std::uint64_t>();  // message index length
        if (compression_.empty()) compression_ = body.str();
        if (!body.ok() || c.offset >= n) return;
        chunks.push_back(std::move(c));
      } else if (op == kStatistics) {
        body.take(8 + 2 + 4 * 4 + 8 + 8);
        const auto map_len = body.num<std::uint32_t>();
        for (std::uint32_t k = 0; k + 10 <= map_len && body.ok(); k += 10) {
          const auto id = body.num<std::uint16_t>();
          counts[id] = body.num<std::uint64_t>();
        }
        if (!body.ok()) return;
      }
    }
    std::sort(chunks.begin(), chunks.end(), [](const ChunkRef& a, const ChunkRef& b) {
      return a.start_time != b.start_time ? a.start_time < b.start_time : a.offset < b.offset;
    });
    channels_ = std::move(channels);
    counts_ = std::move(counts);
    chunks_ = std::move(chunks);
    indexed_ = !chunks_.empty();
  }

  /// A Schema or Channel record into the tables; false when malformed.
  bool define(std::uint8_t op, Fields* body, std::map<std::uint16_t, Channel>* channels) {
    if (op == kSchema) {
      const auto id = body->num<std::uint16_t>();
      std::string name = body->str();
      if (!body->ok()) return false;
      if (id != 0) schemas_[id] = std::move(name);
      return true;
    }
    Channel c;
    const auto id = body->num<std::uint16_t>();
    c.schema = body->num<std::uint16_t>();
    c.topic = body->str();
    c.encoding = body->str();
    if (!body->ok()) return false;
    channels->emplace(id, std::move(c));
    return true;
  }

  /// Reads the whole file once for its channels and message counts (no usable summary).
  void scanAll() {
    indexed_ = false;
    chunks_.clear();
    counts_.clear();
    selected_.clear();
    select("");
    count_all_ = true;
    Ros2Message m;
    std::string why;
    while (next(&m, &why) == Next::kMessage) {
    }
    count_all_ = false;
  }

  void buildTopics() {
    std::map<std::string, Ros2Topic> by_name;
    for (const auto& [id, c] : channels_) {
      Ros2Topic& t = by_name[c.topic];
      if (t.name.empty()) {
        t.name = c.topic;
        const auto s = schemas_.find(c.schema);
        t.type = s == schemas_.end() ? "(no schema)" : s->second;
        t.encoding = c.encoding;
      }
      const auto n = counts_.find(id);
      if (n != counts_.end()) t.count += n->second;
    }
    topics_.clear();
    for (auto& [name, t] : by_name) topics_.push_back(std::move(t));
  }

  /// Loads the chunk record whose content is `body` (cut: the file ends inside it).
  void loadChunk(Fields body, bool cut) {
    body.take(16);  // start and end times
    const auto uncompressed = body.num<std::uint64_t>();
    body.num<std::uint32_t>();  // crc
    const std::string compression = body.str();
    const auto len = body.num<std::uint64_t>();
    if (!body.ok()) {
      chunk_why_ = "a chunk's header is cut short";
      in_chunk_ = true;
      chunk_data_ = nullptr, chunk_size_ = 0, chunk_pos_ = 0;
      return;
    }
    if (compression_.empty()) compression_ = compression;
    const std::size_t have = static_cast<std::size_t>(std::min<std::uint64_t>(len, body.left()));
    chunk_why_ = cut || have < len ? "a chunk is cut short (the file ends inside it)" : "";
    if (compression.empty()) {
      chunk_data_ = body.here();
      chunk_size_ = have;
    } else {
      const std::string why = decompress(compression, body.here(), have, uncompressed, &buffer_);
      if (!why.empty() && chunk_why_.empty()) chunk_why_ = why;
      chunk_data_ = buffer_.data();
      chunk_size_ = buffer_.size();
    }
    chunk_pos_ = 0;
    in_chunk_ = true;
  }

  /// The next wanted message of the loaded chunk; false at its end (or at its cut).
  bool fromChunk(Ros2Message* m) {
    std::uint8_t op = 0;
    Fields body(nullptr, 0);
    bool cut = false;
    while (recordAt(chunk_data_, chunk_size_, &chunk_pos_, &op, &body, &cut)) {
      if (op == kMessage) {
        if (message(body, m)) return true;
      } else if ((op == kSchema || op == kChannel) && !define(op, &body, &channels_)) {
        chunk_why_ = "a malformed schema or channel record";
        return false;
      }
    }
    if (cut && chunk_why_.empty()) chunk_why_ = "a record inside a chunk is cut short";
    return false;
  }

  /// A Message record of a selected channel into *m (counted when scanning).
  bool message(Fields body, Ros2Message* m) {
    const auto channel = body.num<std::uint16_t>();
    body.num<std::uint32_t>();  // sequence
    m->log_time_ns = body.num<std::uint64_t>();
    body.num<std::uint64_t>();  // publish time
    if (!body.ok()) return false;
    if (count_all_) {
      ++counts_[channel];
      return false;
    }
    if (selected_.count(channel) == 0) return false;
    m->data = body.here();
    m->size = body.left();
    return true;
  }

  Next nextChunkIndexed(std::string* why) {
    if (next_chunk_ >= chunks_todo_.size()) {
      done_ = true;
      return Next::kEnd;
    }
    std::size_t pos = static_cast<std::size_t>(chunks_todo_[next_chunk_++]);
    std::uint8_t op = 0;
    Fields body(nullptr, 0);
    bool cut = false;
    if (!recordAt(file_.data(), file_.size(), &pos, &op, &body, &cut) || op != kChunk)
      return cut_at(pos, "the summary's chunk index points at no chunk", why);
    loadChunk(body, false);
    return Next::kMessage;  // (a chunk is loaded: next() reads it)
  }

  Next cut_at(std::size_t pos, const std::string& what, std::string* why) {
    return cut(what + " (byte " + std::to_string(pos) + " of " + std::to_string(file_.size()) + ")",
               why);
  }

  /// The data section read in order: messages outside chunks, chunks, up to Data End.
  Next nextLinear(Ros2Message* m, std::string* why) {
    const std::uint8_t* d = file_.data();
    const std::size_t n = file_.size();
    for (;;) {
      const std::size_t at = pos_;
      std::uint8_t op = 0;
      Fields body(nullptr, 0);
      bool cut = false;
      if (!recordAt(d, n, &pos_, &op, &body, &cut)) {
        if (!cut) return cut_at(at, "the file ends before its Data End record", why);
        // A record cut short: a chunk still gives the records before the cut.
        Fields head(d + at, std::min<std::size_t>(n - at, kRecordHead));
        if (n - at > kRecordHead && head.num<std::uint8_t>() == kChunk) {
          pos_ = n;
          loadChunk(Fields(d + at + kRecordHead, n - at - kRecordHead), true);
          return Next::kMessage;
        }
        return cut_at(at, "a record is cut short (the file ends inside it)", why);
      }
      if (op == kMessage) {
        if (message(body, m)) return Next::kMessage;
      } else if (op == kChunk) {
        loadChunk(body, false);
        return Next::kMessage;
      } else if (op == kSchema || op == kChannel) {
        if (!define(op, &body, &channels_)) return cut_at(at, "a malformed schema or channel", why);
      } else if (op == kDataEnd || op == kFooter) {
        done_ = true;
        return Next::kEnd;
      }
    }
  }

  std::string path_;
  Mapped file_;
  std::map<std::uint16_t, std::string> schemas_;  // id -> name ("sensor_msgs/msg/Image")
  std::map<std::uint16_t, Channel> channels_;
  std::map<std::uint16_t, std::uint64_t> counts_;  // messages per channel
  std::vector<ChunkRef> chunks_;                    // from the summary, in time order
  std::vector<Ros2Topic> topics_;
  std::string compression_;
  bool indexed_{false};
  bool count_all_{false};
  // The reading of the selected topic.
  std::set<std::uint16_t> selected_;
  std::vector<std::uint64_t> chunks_todo_;
  std::size_t next_chunk_{0};
  std::size_t pos_{0};
  bool done_{false};
  bool in_chunk_{false};
  const std::uint8_t* chunk_data_{nullptr};
  std::size_t chunk_size_{0};
  std::size_t chunk_pos_{0};
  std::string chunk_why_;
  std::vector<std::uint8_t> buffer_;
};

}  // namespace

std::unique_ptr<Ros2Storage> openMcap(const std::string& path) {
  return std::make_unique<McapStorage>(path);
}

}  // namespace tcmpc::replay
