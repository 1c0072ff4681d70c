#include "client/record/seq_gaps.h"

namespace kwsim::record {

void SeqGaps::See(const std::string& stream, uint64_t seq, uint64_t step) {
  ++seen_;
  if (step == 0) step = 1;
  auto [it, first] = last_.try_emplace(stream, seq);
  if (first) return;
  const uint64_t last = it->second;
  it->second = seq;
  if (seq <= last) {
    ++restarts_;
    return;
  }
  // seq = last + k*step: k - 1 samples missed (a seq off the step grid
  // rounds down: the recorder never invents a gap it cannot see).
  const uint64_t k = (seq - last) / step;
  if (k > 1) missed_ += k - 1;
}

}  // namespace kwsim::record
