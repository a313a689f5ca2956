// An MCAP chunk's records as they come, and the writer's message statistics: what
// services/recorder/mcap_writer.py's LeanWriter does per message in Python (mcap's own Writer
// and ChunkBuilder are the oracle, byte for byte: tests/test_recorder_writer.py), here one call
// a message. mcap's Writer still closes, compresses and indexes each chunk, through the
// ChunkBuilder interface its adapter (CompiledWriter) gives it.
//
// Records (MCAP spec, little-endian): Message = opcode 0x05, u64 length, u16 channel id,
// u32 sequence, u64 log time, u64 publish time, data; MessageIndex = opcode 0x07, u64 length,
// u16 channel id, u32 byte length of the entries, (u64 log time, u64 offset in the chunk)*.
#include <Python.h>
#include <boost/python.hpp>

#include <cstdint>
#include <cstring>
#include <string>
#include <unordered_map>
#include <vector>

namespace bp = boost::python;

namespace {

constexpr uint8_t kMessage = 0x05;
constexpr uint8_t kMessageIndex = 0x07;

template <typename T>
void put(std::string& out, T v) {  // little-endian, as x86 and ARM hold it
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  out.append(b, sizeof(T));
}

class ChunkRecords {
 public:
  explicit ChunkRecords(size_t chunk_size) : chunk_size_(chunk_size) {}

  // One message into the chunk; `sequence` < 0: the channel's count of messages so far. True
  // when the chunk is then over its size (the writer closes it).
  bool add(int channel, unsigned long long log_time, const bp::object& data,
           unsigned long long publish_time, long long sequence) {
    char* bytes = nullptr;
    Py_ssize_t n = 0;
    if (PyBytes_AsStringAndSize(data.ptr(), &bytes, &n) != 0) bp::throw_error_already_set();
    if (channel < 0 || channel > 0xFFFF) {
      PyErr_SetString(PyExc_ValueError, "ChunkRecords.add: a channel id is 0..65535");
      bp::throw_error_already_set();
    }
    const auto cid = static_cast<uint16_t>(channel);
    auto counted = counts_.find(cid);
    if (counted == counts_.end()) {
      counted = counts_.emplace(cid, 0).first;
      channel_order_.push_back(cid);
    }
    const uint64_t seq = sequence < 0 ? counted->second : static_cast<uint64_t>(sequence);
    ++counted->second;
    // The writer's statistics (Writer.add_message), then the chunk's (ChunkBuilder.add_message).
    if (message_count_ == 0 || log_time < stats_start_) stats_start_ = log_time;
    if (log_time > stats_end_) stats_end_ = log_time;
    ++message_count_;
    if (messages_ == 0 || log_time < start_) start_ = log_time;
    if (log_time > end_) end_ = log_time;
    auto index = index_of_.find(cid);
    if (index == index_of_.end()) {
      index = index_of_.emplace(cid, indexes_.size()).first;
      indexes_.push_back({cid, {}});
    }
    indexes_[index->second].second.push_back({log_time, static_cast<uint64_t>(buffer_.size())});
    ++messages_;
    buffer_.reserve(buffer_.size() + 31 + static_cast<size_t>(n));
    put<uint8_t>(buffer_, kMessage);
    put<uint64_t>(buffer_, 2 + 4 + 8 + 8 + static_cast<uint64_t>(n));
    put<uint16_t>(buffer_, cid);
    put<uint32_t>(buffer_, static_cast<uint32_t>(seq));
    put<uint64_t>(buffer_, log_time);
    put<uint64_t>(buffer_, publish_time);
    buffer_.append(bytes, static_cast<size_t>(n));
    return buffer_.size() > chunk_size_;
  }

  // A record written as it is (a schema or a channel: each chunk repeats none, mcap's way).
  void raw(const bp::object& data) {
    char* bytes = nullptr;
    Py_ssize_t n = 0;
    if (PyBytes_AsStringAndSize(data.ptr(), &bytes, &n) != 0) bp::throw_error_already_set();
    buffer_.append(bytes, static_cast<size_t>(n));
  }

  // The chunk's records so far; the buffer starts again (its indexes and times stay until reset).
  bp::object take() {
    PyObject* out = PyBytes_FromStringAndSize(buffer_.data(), static_cast<Py_ssize_t>(buffer_.size()));
    if (out == nullptr) bp::throw_error_already_set();
    buffer_.clear();
    return bp::object(bp::handle<>(out));
  }

  // [(channel id, its MessageIndex record)], the channels in the order they came in this chunk.
  bp::list indexes() const {
    bp::list out;
    for (const auto& [cid, entries] : indexes_) {
      std::string r;
      const uint32_t len = static_cast<uint32_t>(16 * entries.size());
      put<uint8_t>(r, kMessageIndex);
      put<uint64_t>(r, 2 + 4 + static_cast<uint64_t>(len));
      put<uint16_t>(r, cid);
      put<uint32_t>(r, len);
      for (const auto& [t, offset] : entries) {
        put<uint64_t>(r, t);
        put<uint64_t>(r, offset);
      }
      out.append(bp::make_tuple(static_cast<int>(cid),
                                bp::object(bp::handle<>(PyBytes_FromStringAndSize(
                                    r.data(), static_cast<Py_ssize_t>(r.size()))))));
    }
    return out;
  }

  void reset() {  // ChunkBuilder.reset
    buffer_.clear();
    indexes_.clear();
    index_of_.clear();
    messages_ = 0;
    start_ = end_ = 0;
  }

  // {channel id: messages written}, in the order each channel's first message came (the order
  // mcap's Statistics record lists them).
  bp::dict channel_counts() const {
    bp::dict out;
    for (uint16_t cid : channel_order_) out[static_cast<int>(cid)] = counts_.at(cid);
    return out;
  }

  size_t size() const { return buffer_.size(); }
  unsigned long long messages() const { return messages_; }
  unsigned long long start() const { return start_; }
  unsigned long long end() const { return end_; }
  unsigned long long message_count() const { return message_count_; }
  unsigned long long stats_start() const { return stats_start_; }
  unsigned long long stats_end() const { return stats_end_; }

 private:
  size_t chunk_size_;
  std::string buffer_;
  std::vector<std::pair<uint16_t, std::vector<std::pair<uint64_t, uint64_t>>>> indexes_;
  std::unordered_map<uint16_t, size_t> index_of_;
  std::unordered_map<uint16_t, uint64_t> counts_;
  std::vector<uint16_t> channel_order_;
  uint64_t messages_ = 0, start_ = 0, end_ = 0;
  uint64_t message_count_ = 0, stats_start_ = 0, stats_end_ = 0;
};

}  // namespace

// Registered from the one BOOST_PYTHON_MODULE (native/mission_loop.cpp).
void export_mcap_chunk() {
  bp::class_<ChunkRecords, boost::noncopyable>(
      "ChunkRecords", "An MCAP chunk's records and the writer's statistics (services.recorder.mcap_writer).",
      bp::init<size_t>(bp::args("self", "chunk_size")))
      .def("add", &ChunkRecords::add,
           bp::args("self", "channel_id", "log_time", "data", "publish_time", "sequence"))
      .def("raw", &ChunkRecords::raw, bp::args("self", "data"))
      .def("take", &ChunkRecords::take)
      .def("indexes", &ChunkRecords::indexes)
      .def("reset", &ChunkRecords::reset)
      .def("channel_counts", &ChunkRecords::channel_counts)
      .add_property("size", &ChunkRecords::size)
      .add_property("messages", &ChunkRecords::messages)
      .add_property("start", &ChunkRecords::start)
      .add_property("end", &ChunkRecords::end)
      .add_property("message_count", &ChunkRecords::message_count)
      .add_property("stats_start", &ChunkRecords::stats_start)
      .add_property("stats_end", &ChunkRecords::stats_end);
}
