#pragma once
// A timing context passed down the pipeline (after Recast's rcContext): each stage opens a
// ScopedTimer with its name; the context keeps the stages in order for reports.
#include <chrono>
#include <string>
#include <utility>
#include <vector>

namespace waymark {

class TimingContext {
 public:
  void record(const std::string& stage, double seconds);
  const std::vector<std::pair<std::string, double>>& stages() const { return stages_; }

 private:
  std::vector<std::pair<std::string, double>> stages_;
};

class ScopedTimer {
 public:
  ScopedTimer(TimingContext* ctx, std::string stage);
  ~ScopedTimer();
  ScopedTimer(const ScopedTimer&) = delete;
  ScopedTimer& operator=(const ScopedTimer&) = delete;

 private:
  TimingContext* ctx_;
  std::string stage_;
  std::chrono::steady_clock::time_point start_;
};

}  // namespace waymark
