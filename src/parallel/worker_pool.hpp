#pragma once
// A fixed set of worker threads for index-parallel loops (tune's and falsify's batches). Header-only, internal.
#include <condition_variable>
#include <fmt/format.h>
#include <functional>
#include <mutex>
#include <stdexcept>
#include <thread>
#include <vector>

namespace deltatune::detail {

// A fixed set of worker threads running index-parallel loops; the calling thread takes part. Results are written
// by index, so the outcome does not depend on the thread count or scheduling.
class WorkerPool {
 public:
  // A thread that cannot start (std::system_error, e.g. under a memory or process limit) stops and joins the ones
  // already running before the error leaves: the destructor never runs for a half-built pool.
  explicit WorkerPool(int threads) {
    try {
      for (int i = 1; i < threads; ++i) workers_.emplace_back([this] { loop(); });
    } catch (const std::exception& e) {
      const std::size_t started = workers_.size();
      stop_all();
      throw std::runtime_error(fmt::format("threads {}: could not start worker thread {} ({}); use fewer threads",
                                           threads, started + 1, e.what()));
    }
  }
  ~WorkerPool() { stop_all(); }
  /// Threads that run a loop, the calling one included.
  std::size_t threads() const { return workers_.size() + 1; }
  void run(std::size_t n, const std::function<void(std::size_t)>& f) {
    if (workers_.empty() || n <= 1) {
      for (std::size_t i = 0; i < n; ++i) f(i);
      return;
    }
    {
      std::lock_guard<std::mutex> lk(m_);
      job_ = &f;
      n_ = n;
      next_ = 0;
      done_ = 0;
      ++generation_;
    }
    cv_.notify_all();
    work();
    std::unique_lock<std::mutex> lk(m_);
    done_cv_.wait(lk, [&] { return done_ == n_; });
    job_ = nullptr;
  }

 private:
  void work() {
    for (;;) {
      std::size_t i;
      const std::function<void(std::size_t)>* job;
      {
        std::lock_guard<std::mutex> lk(m_);
        if (!job_ || next_ >= n_) return;
        i = next_++;
        job = job_;
      }
      (*job)(i);
      {
        std::lock_guard<std::mutex> lk(m_);
        if (++done_ == n_) done_cv_.notify_all();
      }
    }
  }
  void stop_all() {
    {
      std::lock_guard<std::mutex> lk(m_);
      quit_ = true;
    }
    cv_.notify_all();
    for (auto& t : workers_)
      if (t.joinable()) t.join();
    workers_.clear();
  }
  void loop() {
    std::size_t seen = 0;
    for (;;) {
      {
        std::unique_lock<std::mutex> lk(m_);
        cv_.wait(lk, [&] { return quit_ || (generation_ != seen && job_ != nullptr); });
        if (quit_) return;
        seen = generation_;
      }
      work();
    }
  }
  std::vector<std::thread> workers_;
  std::mutex m_;
  std::condition_variable cv_, done_cv_;
  const std::function<void(std::size_t)>* job_ = nullptr;
  std::size_t n_ = 0, next_ = 0, done_ = 0, generation_ = 0;
  bool quit_ = false;
};

}  // namespace deltatune::detail
