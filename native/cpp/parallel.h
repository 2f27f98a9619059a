// Worker threads that cannot take the process down. A C++ exception escaping a std::thread
// calls std::terminate, and inside Blender that kills the artist's session without a message
// (bad_alloc decoding a huge texture, a failed allocation in the guide). ThreadErrors captures
// the first exception of any worker, lets the others stop at their next item, and rethrows it on
// the calling thread, where the binding turns it into a Python exception.
#pragma once
#include <algorithm>
#include <atomic>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

namespace vxpg {

class ThreadErrors {
 public:
  // Runs f(); an exception is captured instead of propagating.
  template <typename F>
  void run(F&& f) noexcept {
    try {
      f();
    } catch (...) {
      std::lock_guard<std::mutex> lk(m_);
      if (!error_) error_ = std::current_exception();
      failed_.store(true, std::memory_order_relaxed);
    }
  }
  bool failed() const { return failed_.load(std::memory_order_relaxed); }
  // On the calling thread, after the workers joined.
  void rethrow() const {
    if (error_) std::rethrow_exception(error_);
  }

 private:
  std::mutex m_;
  std::exception_ptr error_;
  std::atomic<bool> failed_{false};
};

// fn(i) for i in [0, n) on `threads` threads taking items from a shared counter (deterministic
// as long as fn(i) writes only its own outputs); the first exception is rethrown here.
template <typename F>
void parallel_for(int threads, size_t n, F fn) {
  if (n == 0) return;
  const int t = std::max(1, std::min<int>(threads, int(n)));
  if (t == 1) {
    for (size_t i = 0; i < n; ++i) fn(i);
    return;
  }
  std::atomic<size_t> next{0};
  ThreadErrors errors;
  std::vector<std::thread> pool;
  pool.reserve(t);
  for (int k = 0; k < t; ++k)
    pool.emplace_back([&] {
      errors.run([&] {
        for (size_t i; !errors.failed() && (i = next.fetch_add(1)) < n;) fn(i);
      });
    });
  for (auto& th : pool) th.join();
  errors.rethrow();
}

}  // namespace vxpg
