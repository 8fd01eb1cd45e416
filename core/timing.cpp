#include "core/timing.h"

namespace waymark {

void TimingContext::record(const std::string& stage, double seconds) {
  for (auto& s : stages_) {
    if (s.first == stage) {
      s.second += seconds;
      return;
    }
  }
  stages_.emplace_back(stage, seconds);
}

ScopedTimer::ScopedTimer(TimingContext* ctx, std::string stage)
    : ctx_(ctx), stage_(std::move(stage)), start_(std::chrono::steady_clock::now()) {}

ScopedTimer::~ScopedTimer() {
  if (!ctx_) return;
  std::chrono::duration<double> d = std::chrono::steady_clock::now() - start_;
  ctx_->record(stage_, d.count());
}

}  // namespace waymark
