// Counting the samples a recorder missed from the sequence numbers the
// samples carry (ToolState.seq, FsmTransition.seq, VoxelEdit.seq,
// DeviceInput.seq, XrayImage.image_seq), per stream (a key such as the
// attempt or the device). Pure: no DDS, no I/O.
#pragma once

#include <cstdint>
#include <map>
#include <string>

namespace kwsim::record {

class SeqGaps {
 public:
  // A sample of `stream` with sequence `seq`, which advances by `step`
  // between consecutive samples. A sequence that goes back is a new run of
  // the stream (a restarted server or device), not a gap.
  void See(const std::string& stream, uint64_t seq, uint64_t step = 1);
  uint64_t missed() const { return missed_; }    // samples skipped over
  uint64_t restarts() const { return restarts_; }
  uint64_t seen() const { return seen_; }

 private:
  std::map<std::string, uint64_t> last_;
  uint64_t missed_ = 0, restarts_ = 0, seen_ = 0;
};

}  // namespace kwsim::record
